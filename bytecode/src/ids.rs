//! One id per row of a module's tables, from the compiler to the host: the
//! compiler's tree, the VM's scheduler and the host's handles name a
//! behaviour, a rule, an event, a sensor, a function, a global or an
//! extern with these, so that one can never be passed where another is
//! meant. Each is the row's index in its
//! table; trace records keep the raw index and get names only at the JSON
//! edge. (Instruction operands are narrower, `instr::EventIdx` and the
//! like: the encoding's widths, made from these at code generation.)

macro_rules! id {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub struct $name(pub u32);

        impl $name {
            /// The index into the module table.
            pub fn ix(self) -> usize {
                self.0 as usize
            }

            /// Every row of a table of `len` rows, in order.
            pub fn rows(len: usize) -> impl Iterator<Item = $name> {
                (0..len as u32).map($name)
            }
        }

        /// The 16-bit operand an instruction names the row with, where it
        /// fits (the format's limits refuse a module where it does not).
        impl TryFrom<$name> for u16 {
            type Error = core::num::TryFromIntError;
            fn try_from(id: $name) -> Result<u16, Self::Error> {
                u16::try_from(id.0)
            }
        }
    };
}

id!(
    /// A `$Behaviour`: its row in `Module::behaviours`.
    BehId
);
id!(
    /// An event rule `#...`: its row in `Module::rules`.
    RuleId
);
id!(
    /// An `@Event`: its row in `Module::events`.
    EventId
);
id!(
    /// A `sensor`: its row in `Module::sensors`.
    SensorId
);
id!(
    /// A function (`fn`, a behaviour's body, a hook, a detector, a
    /// handler): its row in `Module::funcs`.
    FuncId
);
id!(
    /// A `var` or `const`: its row in `Module::globals`.
    GlobalId
);
id!(
    /// An `extern fn`: its row in `Module::externs`.
    ExternId
);
id!(
    /// A resource a behaviour `uses`: its row in `Module::resources`.
    ResourceId
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_id_is_its_row_and_narrows_to_an_operand_only_where_it_fits() {
        assert_eq!(EventId(7).ix(), 7);
        assert_eq!(u16::try_from(GlobalId(65_535)), Ok(65_535));
        assert!(u16::try_from(FuncId(65_536)).is_err());
        assert!(BehId(1) < BehId(2));
    }
}
