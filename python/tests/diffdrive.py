"""A small differential-drive robot for closed-loop tests of RPL programs.

The robot has a pose (x, y, theta), takes a linear and an angular velocity
(what the program's `drive` extern commands), and has a round bumper that
closes when it touches a box obstacle; it cannot drive into the box.
Integration is exact for constant velocities over a step (an arc), so the
simulation is deterministic and needs no random numbers.
"""

import math
from dataclasses import dataclass


@dataclass
class Pose:
    x: float
    y: float
    theta: float


@dataclass
class Box:
    """An axis-aligned obstacle: its corners (x0, y0) and (x1, y1)."""

    x0: float
    y0: float
    x1: float
    y1: float

    def distance(self, x: float, y: float) -> float:
        dx = max(self.x0 - x, 0.0, x - self.x1)
        dy = max(self.y0 - y, 0.0, y - self.y1)
        return math.hypot(dx, dy)


class DiffDrive:
    """The robot. `drive(v, w)` is the host function RPL calls."""

    RADIUS = 0.15

    def __init__(self, obstacles=(), pose=None):
        self.pose = pose or Pose(0.0, 0.0, 0.0)
        self.v = 0.0
        self.w = 0.0
        self.obstacles = list(obstacles)
        self.commands = 0
        self.path = [(self.pose.x, self.pose.y)]

    def drive(self, v: float, w: float) -> None:
        self.v, self.w = v, w
        self.commands += 1

    def touching(self) -> bool:
        return any(b.distance(self.pose.x, self.pose.y) <= self.RADIUS + 1e-9 for b in self.obstacles)

    def step(self, dt: float) -> None:
        p = self.pose
        if abs(self.w) < 1e-12:
            nx, ny = p.x + self.v * dt * math.cos(p.theta), p.y + self.v * dt * math.sin(p.theta)
        else:
            r = self.v / self.w
            nt = p.theta + self.w * dt
            nx = p.x + r * (math.sin(nt) - math.sin(p.theta))
            ny = p.y - r * (math.cos(nt) - math.cos(p.theta))
        theta = math.atan2(math.sin(p.theta + self.w * dt), math.cos(p.theta + self.w * dt))
        # A move that would go into an obstacle stops at it (the bumper
        # then reads closed); turning on the spot is always possible.
        if any(b.distance(nx, ny) < self.RADIUS for b in self.obstacles):
            nx, ny = p.x, p.y
        self.pose = Pose(nx, ny, theta)
        self.path.append((nx, ny))

    def odom(self) -> dict:
        """The pose as the RPL record `Pose` (a dict by field name)."""
        return {"x": self.pose.x, "y": self.pose.y, "theta": self.pose.theta}

    def bumper(self) -> bool:
        # Closed when touching and pushing towards the obstacle.
        if not self.obstacles:
            return False
        ahead_x = self.pose.x + 0.02 * math.cos(self.pose.theta)
        ahead_y = self.pose.y + 0.02 * math.sin(self.pose.theta)
        return self.v > 0 and any(b.distance(ahead_x, ahead_y) < self.RADIUS for b in self.obstacles)
