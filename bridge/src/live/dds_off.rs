//! A build without the `dds` feature: `protocol = "ros2-dds"` is refused
//! when the bridge opens, saying how to build with it. `Dds` has no
//! values, so nothing else here can run.

use super::{BridgeError, Shared};
use crate::binding::Binding;
use rpl_bytecode::ids::ExternId;
use rpl_bytecode::Value;
use rpl_vm::Ticket;
use std::sync::Arc;

pub(super) enum Dds {}

impl Dds {
    pub(super) fn open(binding: &Binding) -> Result<Dds, BridgeError> {
        Err(BridgeError(format!(
            "{}: protocol = \"ros2-dds\" needs DDS, which this rpl was built without: `cargo build --release --features dds` (docs/ros2.md)",
            binding.file
        )))
    }
    pub(super) fn start(self: &Arc<Self>, _: &Binding, _: &Arc<Shared>) -> Result<(), BridgeError> {
        match **self {}
    }
    pub(super) fn call(&self, _: &Shared, _: ExternId, _: Ticket, _: &[Value]) -> bool {
        match *self {}
    }
    pub(super) fn forget(&self, _: &[Ticket]) {
        match *self {}
    }
    pub(super) fn notify(&self, _: &Shared, _: &str, _: Ticket, _: ExternId) {
        match *self {}
    }
    pub(super) fn action_servers(&self) -> Arc<super::Servers> {
        match *self {}
    }
    pub(super) fn rosout(&self, _: &Shared, _: &[Value]) {
        match *self {}
    }
    pub(super) fn follow_clock(
        &self,
        _: &str,
        _: &Arc<Shared>,
        _: super::Codec,
        _: super::OnClock,
    ) -> Result<(), BridgeError> {
        match *self {}
    }
    pub(super) fn publish(&self, _: &Shared, _: usize, _: Vec<u8>) {
        match *self {}
    }
    pub(super) fn answer(&self, _: &Shared, _: &str, _: i64, _: Result<Vec<u8>, String>) {
        match *self {}
    }
    pub(super) fn reached(&self) -> usize {
        match *self {}
    }
    pub(super) fn id(&self) -> String {
        match *self {}
    }
    pub(super) fn stop(&self) {
        match *self {}
    }
}
