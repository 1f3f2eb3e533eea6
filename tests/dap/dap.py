"""A Debug Adapter Protocol client, written from the protocol's
specification (microsoft.github.io/debug-adapter-protocol): Content-Length
framed JSON messages on the adapter's stdin and stdout, requests answered
by responses with the request's `seq`, events in between. It knows nothing
of rpl's code; the tests drive `rpl debug` with it."""

import json
import subprocess


class DapError(Exception):
    pass


class Dap:
    def __init__(self, argv, cwd=None):
        self.proc = subprocess.Popen(
            argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd
        )
        self.seq = 0
        self.events = []

    def _write(self, msg):
        body = json.dumps(msg).encode()
        self.proc.stdin.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)
        self.proc.stdin.flush()

    def _read(self):
        length = None
        while True:
            line = self.proc.stdout.readline()
            if not line:
                raise DapError("the adapter closed its output: " + self.proc.stderr.read().decode())
            line = line.strip()
            if not line:
                if length is not None:
                    break
                continue
            key, _, value = line.decode().partition(":")
            if key.lower() == "content-length":
                length = int(value.strip())
        return json.loads(self.proc.stdout.read(length))

    def request(self, command, **arguments):
        """Sends a request and returns its response (events that come
        first are kept in `events`)."""
        self.seq += 1
        seq = self.seq
        self._write({"seq": seq, "type": "request", "command": command, "arguments": arguments})
        while True:
            msg = self._read()
            if msg["type"] == "event":
                self.events.append(msg)
            elif msg["type"] == "response" and msg["request_seq"] == seq:
                return msg

    def ok(self, command, **arguments):
        r = self.request(command, **arguments)
        if not r["success"]:
            raise DapError(f"{command} failed: {r.get('message')}")
        return r.get("body", {})

    def event(self, name):
        """The first event `name` not yet taken, reading on until it comes."""
        while True:
            for i, e in enumerate(self.events):
                if e["event"] == name:
                    return self.events.pop(i)["body"]
            msg = self._read()
            if msg["type"] == "event":
                self.events.append(msg)

    def close(self):
        try:
            self.request("disconnect")
        except (DapError, BrokenPipeError):
            pass
        self.proc.stdin.close()
        return self.proc.wait(timeout=30)
