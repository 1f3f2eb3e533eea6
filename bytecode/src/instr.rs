//! The instruction set, defined once.
//!
//! [`for_each_op!`] is the single table of every instruction: its opcode,
//! name, operands and effect. The enum [`Instr`], the 32-bit encoding, the
//! decoder, the operand walk the verifier uses and the disassembler's names
//! are all generated from it, so they cannot disagree. `spec/bytecode.md`
//! prints the same table (a test keeps them equal).
//!
//! Every instruction is one 32-bit word: the opcode in the low 8 bits, then
//! the operands packed upward in the order written, 24 bits at most. Every
//! instruction costs one unit of fuel, and one that compares, formats or
//! copies an aggregate costs its work too ([`crate::work`]).
//!
//! Notation: `R[x]` a register of the current frame, `K[x]` the constant
//! pool, `G[x]` a global, `S[x]` a latched sensor, `pc` the index of the
//! next instruction. Booleans are integers 0 and 1; durations are integer
//! microseconds.
#[allow(unused_imports)]
use crate::prelude::*;

use core::fmt;

/// Defines a `u8` or `u16` operand newtype with its bit width.
macro_rules! operand_types {
    ($( $(#[$doc:meta])* $name:ident($inner:ty, $bits:literal, $kind:ident); )*) => {
        $(
            $(#[$doc])*
            #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
            pub struct $name(pub $inner);

            impl $name {
                /// Its width in the encoding.
                pub const BITS: u32 = $bits;
                #[inline]
                fn to_bits(self) -> u32 {
                    (self.0 as u32) & ((1u32 << $bits) - 1)
                }
                #[inline]
                fn from_bits(bits: u32) -> Self {
                    $name(bits as $inner)
                }
                /// As an [`Operand`].
                #[inline]
                pub const fn operand(self) -> Operand {
                    Operand::$kind(self.0 as _)
                }
            }
        )*

        /// An operand with the table it refers to, for the verifier and the
        /// disassembler.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        #[allow(missing_docs)] // one variant per operand type, as the table names them
        pub enum Operand { $( $kind(<$name as OperandRepr>::Wide), )* }

        /// The kinds of operand, as named in the instruction table.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        #[allow(missing_docs)] // as `Operand`
        pub enum OperandKind { $( $kind, )* }

        impl Operand {
            /// Its kind.
            pub const fn kind(self) -> OperandKind {
                match self { $( Operand::$kind(_) => OperandKind::$kind, )* }
            }
        }
    };
}

/// Maps an operand newtype to the integer type [`Operand`] carries.
pub trait OperandRepr {
    /// The integer type.
    type Wide;
}

operand_types! {
    /// A register of the current frame.
    Reg(u8, 8, Reg);
    /// An index into the constant pool.
    ConstIdx(u16, 16, Const);
    /// A function, by index.
    FuncIdx(u16, 16, Func);
    /// A native the module imports, by index in the module's native table.
    NativeIdx(u16, 16, Native);
    /// An extern the module imports, by index.
    ExternIdx(u16, 16, Extern);
    /// An event, by index.
    EventIdx(u16, 16, Event);
    /// A behaviour, by index.
    BehaviourIdx(u16, 16, Behaviour);
    /// A global, by index.
    GlobalIdx(u16, 16, Global);
    /// A sensor channel, by index.
    SensorIdx(u16, 16, Sensor);
    /// A `when` site: a slot of edge state.
    SiteIdx(u16, 16, Site);
    /// A jump offset, relative to the next instruction.
    Jump(i16, 16, Jump);
    /// A short jump offset, relative to the next instruction (the fused
    /// compare-and-branch instructions, which have 8 bits left for it).
    ShortJump(i8, 8, ShortJump);
    /// A small signed immediate.
    Imm8(i8, 8, Imm8);
    /// A small signed immediate.
    Imm16(i16, 16, Imm16);
    /// A count of registers, or a field's position in a record.
    Count(u8, 8, Count);
    /// An entry of the module's type table.
    TypeIdx(u16, 16, Type);
    /// The most times a bounded loop may run (`LoopInit`).
    Trips(u16, 16, Trips);
}

macro_rules! wide {
    ($($t:ident => $w:ty),*) => { $( impl OperandRepr for $t { type Wide = $w; } )* };
}
wide!(Reg => u8, ConstIdx => u16, FuncIdx => u16, NativeIdx => u16, ExternIdx => u16, EventIdx => u16,
      BehaviourIdx => u16, GlobalIdx => u16, SensorIdx => u16, SiteIdx => u16, Jump => i16, ShortJump => i8, Imm8 => i8,
      Imm16 => i16, Count => u8, TypeIdx => u16, Trips => u16);

/// Calls `$m!` with the whole instruction table.
#[macro_export]
macro_rules! for_each_op {
    ($m:ident) => {
        $m! {
            // ---- moves and loads
            0x00 Move { dst: Reg, src: Reg } [custom] any "R[dst] := R[src]";
            0x01 LoadK { dst: Reg, k: ConstIdx } [custom] any "R[dst] := K[k]";
            0x02 LoadI { dst: Reg, imm: Imm16 } [=> dst: Int] any "R[dst] := imm (an int)";
            0x03 GetGlobal { dst: Reg, g: GlobalIdx } [custom] any "R[dst] := G[g]";
            0x04 SetGlobal { src: Reg, g: GlobalIdx } [custom] any "G[g] := R[src]";
            0x05 GetSensor { dst: Reg, s: SensorIdx } [custom] any "R[dst] := S[s], the value latched this tick";
            // ---- integer (and duration, bool) arithmetic: overflow faults
            0x10 AddI { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Int] any "R[dst] := R[a] + R[b]; fault on overflow";
            0x11 SubI { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Int] any "R[dst] := R[a] - R[b]; fault on overflow";
            0x12 MulI { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Int] any "R[dst] := R[a] * R[b]; fault on overflow";
            0x13 DivI { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Int] any "R[dst] := R[a] / R[b], truncated; fault on zero or overflow";
            0x14 RemI { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Int] any "R[dst] := R[a] % R[b], sign of R[a]; fault on zero";
            0x15 NegI { dst: Reg, a: Reg } [a: Int => dst: Int] any "R[dst] := -R[a]; fault on overflow";
            0x16 AddImm { dst: Reg, a: Reg, imm: Imm8 } [a: Int => dst: Int] any "R[dst] := R[a] + imm; fault on overflow";
            0x17 RemImm { dst: Reg, a: Reg, imm: Imm8 } [a: Int => dst: Int] any "R[dst] := R[a] % imm, sign of R[a]; fault if imm is 0";
            // ---- float arithmetic: IEEE-754 binary64
            0x20 AddF { dst: Reg, a: Reg, b: Reg } [a: Float, b: Float => dst: Float] any "R[dst] := R[a] + R[b]";
            0x21 SubF { dst: Reg, a: Reg, b: Reg } [a: Float, b: Float => dst: Float] any "R[dst] := R[a] - R[b]";
            0x22 MulF { dst: Reg, a: Reg, b: Reg } [a: Float, b: Float => dst: Float] any "R[dst] := R[a] * R[b]";
            0x23 DivF { dst: Reg, a: Reg, b: Reg } [a: Float, b: Float => dst: Float] any "R[dst] := R[a] / R[b]";
            0x24 RemF { dst: Reg, a: Reg, b: Reg } [a: Float, b: Float => dst: Float] any "R[dst] := fmod(R[a], R[b])";
            0x25 NegF { dst: Reg, a: Reg } [a: Float => dst: Float] any "R[dst] := -R[a]";
            0x26 Sqrt { dst: Reg, a: Reg } [a: Float => dst: Float] any "R[dst] := sqrt(R[a]) (libm; the native `sqrt`)";
            0x27 IntToFloat { dst: Reg, a: Reg } [a: Int => dst: Float] any "R[dst] := R[a] as the nearest float (the native `float(int)`)";
            // ---- durations with floats
            0x28 MulDF { dst: Reg, a: Reg, b: Reg } [a: Int, b: Float => dst: Int] any "R[dst] := round(R[a] * R[b]) µs (duration × float); fault if not finite or out of range";
            0x29 DivDF { dst: Reg, a: Reg, b: Reg } [a: Int, b: Float => dst: Int] any "R[dst] := round(R[a] / R[b]) µs (duration / float); fault if not finite or out of range";
            0x2A DivDD { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Float] any "R[dst] := R[a] / R[b] as a float (duration / duration)";
            0x2B MulAddF { dst: Reg, a: Reg, b: Reg } [dst: Float, a: Float, b: Float => dst: Float] any "R[dst] := R[dst] + R[a] * R[b], the product rounded first: `x += a * b` as MulF then AddF, in one (never a fused multiply-add)";
            // ---- strings
            0x30 Concat { dst: Reg, a: Reg, b: Reg } [a: Str, b: Str => dst: Str] any "R[dst] := R[a] ++ R[b]; fault past the string memory limit";
            0x31 ConcatN { dst: Reg, base: Reg, count: Count } [custom] any "R[dst] := R[base] ++ R[base+1] ++ … ++ R[base+count-1] (strings; the empty string if count is 0), made once (a chain of `+`, and `format`); fault past the string memory limit";
            // ---- comparisons: the result is 0 or 1
            0x40 EqI { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Int] any "R[dst] := R[a] == R[b] (ints)";
            0x41 NeI { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Int] any "R[dst] := R[a] != R[b] (ints)";
            0x42 LtI { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Int] any "R[dst] := R[a] < R[b] (ints)";
            0x43 LeI { dst: Reg, a: Reg, b: Reg } [a: Int, b: Int => dst: Int] any "R[dst] := R[a] <= R[b] (ints)";
            0x44 EqF { dst: Reg, a: Reg, b: Reg } [a: Float, b: Float => dst: Int] any "R[dst] := R[a] == R[b] (floats, IEEE)";
            0x45 NeF { dst: Reg, a: Reg, b: Reg } [a: Float, b: Float => dst: Int] any "R[dst] := R[a] != R[b] (floats, IEEE)";
            0x46 LtF { dst: Reg, a: Reg, b: Reg } [a: Float, b: Float => dst: Int] any "R[dst] := R[a] < R[b] (floats, IEEE)";
            0x47 LeF { dst: Reg, a: Reg, b: Reg } [a: Float, b: Float => dst: Int] any "R[dst] := R[a] <= R[b] (floats, IEEE)";
            0x48 EqS { dst: Reg, a: Reg, b: Reg } [a: Str, b: Str => dst: Int] any "R[dst] := R[a] == R[b] (strings)";
            0x49 NeS { dst: Reg, a: Reg, b: Reg } [a: Str, b: Str => dst: Int] any "R[dst] := R[a] != R[b] (strings)";
            0x4A LtS { dst: Reg, a: Reg, b: Reg } [a: Str, b: Str => dst: Int] any "R[dst] := R[a] < R[b] (strings, bytewise)";
            0x4B LeS { dst: Reg, a: Reg, b: Reg } [a: Str, b: Str => dst: Int] any "R[dst] := R[a] <= R[b] (strings, bytewise)";
            0x4C Not { dst: Reg, a: Reg } [a: Int => dst: Int] any "R[dst] := 1 - R[a] (bools)";
            0x4D EqImm { dst: Reg, a: Reg, imm: Imm8 } [a: Int => dst: Int] any "R[dst] := R[a] == imm (ints)";
            0x4E NeImm { dst: Reg, a: Reg, imm: Imm8 } [a: Int => dst: Int] any "R[dst] := R[a] != imm (ints)";
            // ---- control
            0x50 Jmp { off: Jump } [=>] any term "pc += off";
            0x51 JmpIf { cond: Reg, off: Jump } [cond: Int =>] any "if R[cond] != 0 then pc += off";
            0x52 JmpIfNot { cond: Reg, off: Jump } [cond: Int =>] any "if R[cond] == 0 then pc += off";
            0x53 JmpLtI { a: Reg, b: Reg, off: ShortJump } [a: Int, b: Int =>] any "if R[a] < R[b] (ints) then pc += off";
            0x54 ForLoop { i: Reg, n: Reg, off: ShortJump } [i: Int, n: Int => i: Int] any "R[i] += 1 (fault on overflow); if R[i] < R[n] (ints) then pc += off";
            0x55 Ret { src: Reg } [custom] any term "return R[src] to the caller's R[base]";
            0x56 RetNone {} [=>] any term "return nothing";
            0x57 LoopInit { c: Reg, k: Trips } [=> c: Counter] any "R[c] := k (k >= 1): the loop that starts at the next instruction runs at most k times";
            0x58 LoopBack { c: Reg, off: Jump } [c: Counter =>] any "R[c] -= 1; if R[c] > 0 then pc += off (the one backward jump bounded code may use: see `Bound`)";
            0x59 JmpNeImm { a: Reg, imm: Imm8, off: ShortJump } [a: Int =>] any "if R[a] != imm (ints) then pc += off (`if x == k` fused: EqImm and JmpIfNot in one)";
            0x5A JmpEqImm { a: Reg, imm: Imm8, off: ShortJump } [a: Int =>] any "if R[a] == imm (ints) then pc += off (`if x != k` fused)";
            0x5B JmpGeImm { a: Reg, imm: Imm8, off: ShortJump } [a: Int =>] any "if R[a] >= imm (ints) then pc += off (`if x < k` fused: LoadI, LtI and JmpIfNot in one; `if x <= k` as `x < k + 1`)";
            0x5C JmpLeImm { a: Reg, imm: Imm8, off: ShortJump } [a: Int =>] any "if R[a] <= imm (ints) then pc += off (`if x > k` fused; `if x >= k` as `x > k - 1`)";
            0x5D Switch { a: Reg, lo: Imm8, n: Count } [a: Int =>] any term "a jump table: the n + 1 instructions after it are its entries, each a `Jmp`; control goes where entry R[a] - lo goes if lo <= R[a] < lo + n, else where entry n (the default) goes. The entries are read, not run: the whole is one instruction (`match`, and `if x == a … else if x == b …` on one value)";
            0x5E JmpLtF { a: Reg, b: Reg, off: ShortJump } [a: Float, b: Float =>] any "if R[a] < R[b] (floats, IEEE) then pc += off (`LtF` and `JmpIf` in one)";
            0x5F JmpNotLtF { a: Reg, b: Reg, off: ShortJump } [a: Float, b: Float =>] any "if not R[a] < R[b] (floats, IEEE: taken when either is NaN) then pc += off (`if x < y` fused: `LtF` and `JmpIfNot` in one)";
            // ---- calls: arguments in R[base..], the result in R[base]
            0x60 Call { f: FuncIdx, base: Reg } [custom] any "call function f with its arguments in R[base..]; its result goes to R[base]; fault past the call-depth limit, or if the callee's frame would pass the VM's memory limit";
            0x61 CallNative { n: NativeIdx, base: Reg } [custom] any "call native n on R[base..]; result in R[base]";
            0x62 CallExtern { x: ExternIdx, base: Reg } [custom] any "call host extern x on R[base..]; result in R[base]";
            0x63 CallAsync { x: ExternIdx, base: Reg } [custom] behaviour block "start async extern x on R[base..] and block until the host completes it; result in R[base]";
            0x64 Log { base: Reg, count: Count } [custom] any "write R[base..base+count] to the trace as text; the native table gives each register's type";
            0x65 CallAsyncWithin { x: ExternIdx, base: Reg } [custom] behaviour block "start async extern x on R[base..base+n] (n its parameters) with the deadline R[base+m], m = max(n, 1) (a duration), and block until the host completes it, R[base] := its result and R[base+m] := 1, or until the deadline passes, when the call is cancelled (the host is told), R[base] := the result type's zero and R[base+m] := 0";
            // ---- time
            0x70 Wait { d: Reg } [d: Int =>] behaviour block "block for the duration R[d]";
            0x71 WaitTick {} [=>] behaviour block "block until the next tick";
            0x72 WaitSensor { s: SensorIdx } [=>] behaviour block "block until the first later tick whose inputs change S[s] (a `wait until` whose condition reads nothing else that can change: semantics 2.4)";
            // ---- events and behaviours
            0x80 Emit { e: EventIdx, base: Reg } [custom] emitter "queue event e with values R[base..] for the next tick";
            0x81 Fire { e: EventIdx, base: Reg } [custom] detector "make event e (this detector's) occur this tick with R[base..]; once per tick";
            0x82 Edge { r: Reg, site: SiteIdx } [r: Int =>] detector "R[r] := R[r] && !W[site]; W[site] := old R[r] (the `when` edge)";
            0x83 Join { b: BehaviourIdx, base: Reg } [custom] handler "join behaviour b with arguments R[base..]";
            0x84 Suspend { b: BehaviourIdx } [=>] handler "suspend behaviour b";
            0x85 Resume { b: BehaviourIdx } [=>] handler "resume behaviour b";
            0x86 Quit { b: BehaviourIdx } [=>] handler "quit behaviour b";
            0x87 Restart { b: BehaviourIdx, base: Reg } [custom] handler "quit behaviour b and join it anew with arguments R[base..]";
            0x88 JoinAt { b: BehaviourIdx, base: Reg } [custom] handler "join instance R[base+n] (n its parameters) of instanced behaviour b with arguments R[base..base+n]; fault unless 0 <= R[base+n] < its instance bound";
            0x89 SuspendAt { b: BehaviourIdx, k: Reg } [k: Int =>] handler "suspend instance R[k] of instanced behaviour b; fault unless 0 <= R[k] < its instance bound";
            0x8A ResumeAt { b: BehaviourIdx, k: Reg } [k: Int =>] handler "resume instance R[k] of instanced behaviour b; fault unless 0 <= R[k] < its instance bound";
            0x8B QuitAt { b: BehaviourIdx, k: Reg } [k: Int =>] handler "quit instance R[k] of instanced behaviour b; fault unless 0 <= R[k] < its instance bound";
            0x8C RestartAt { b: BehaviourIdx, base: Reg } [custom] handler "quit instance R[base+n] (n its parameters) of instanced behaviour b and join it anew with arguments R[base..base+n]; fault unless 0 <= R[base+n] < its instance bound";
            // ---- records and lists: values, shared until written (copy on write)
            0x90 MakeRecord { dst: Reg, t: TypeIdx } [custom] any "R[dst] := a record of type t with the fields R[dst..dst+n], n its field count; fault past the memory limit";
            0x91 GetField { dst: Reg, a: Reg, i: Count } [custom] any "R[dst] := field i of the record R[a]";
            0x92 SetField { a: Reg, i: Count, src: Reg } [custom] any "field i of the record R[a] := R[src]; a shared record is copied first (fault past the memory limit)";
            0x93 MakeList { dst: Reg, t: TypeIdx } [custom] any "R[dst] := an empty list of type t; fault past the memory limit";
            0x94 Index { dst: Reg, a: Reg, i: Reg } [custom] any "R[dst] := R[a][R[i]]; fault unless 0 <= R[i] < len(R[a])";
            0x95 SetIndex { a: Reg, i: Reg, src: Reg } [custom] any "R[a][R[i]] := R[src]; fault unless 0 <= R[i] < len(R[a]); a shared list is copied first";
            0x96 Len { dst: Reg, a: Reg } [custom] any "R[dst] := the length of the list R[a]";
            0x97 Push { a: Reg, src: Reg } [custom] any "append R[src] to the list R[a]; fault if it is full; a shared list is copied first";
            0x98 Pop { dst: Reg, a: Reg } [custom] any "R[dst] := the last element of the list R[a], removed; fault if it is empty";
            0x99 EqA { dst: Reg, a: Reg, b: Reg } [custom] any "R[dst] := R[a] == R[b] (records or lists of one type, item by item; floats as IEEE)";
            0x9A NeA { dst: Reg, a: Reg, b: Reg } [custom] any "R[dst] := R[a] != R[b] (records or lists of one type)";
            0x9B ToStr { dst: Reg, t: TypeIdx } [custom] any "R[dst] := R[dst] as text, read as type t (a record, list or enum), as the trace prints it; fault past the string memory limit";
            0x9C PushG { g: GlobalIdx, src: Reg } [custom] any "append R[src] to the list G[g] in place (`g.push(x)` on a global); fault if it is full; a shared list is copied first";
            0x9D PopG { dst: Reg, g: GlobalIdx } [custom] any "R[dst] := the last element of the list G[g], removed in place (`g.pop()` on a global); fault if it is empty";
            0x9E Insert { a: Reg, i: Reg, src: Reg } [custom] any "insert R[src] into the list R[a] at R[i], the elements from it on moved up one; fault if it is full or unless 0 <= R[i] <= len(R[a]); a shared list is copied first";
            0x9F Remove { dst: Reg, a: Reg, i: Reg } [custom] any "R[dst] := R[a][R[i]], removed, the elements after it moved down one; fault unless 0 <= R[i] < len(R[a]); a shared list is copied first";
            0xA0 SwapRemove { dst: Reg, a: Reg, i: Reg } [custom] any "R[dst] := R[a][R[i]], its place taken by the last element; fault unless 0 <= R[i] < len(R[a]); a shared list is copied first";
            0xA1 Clear { a: Reg } [custom] any "R[a] := the list R[a] emptied (a shared list is left to its other owners)";
            0xA2 Find { dst: Reg, a: Reg, src: Reg } [custom] any "R[dst] := the index of the first element of the list R[a] equal to R[src], or -1 (item by item; floats as IEEE)";
            0xA3 Min { dst: Reg, a: Reg } [custom] any "R[dst] := the first least element of the list R[a] (ints, strings bytewise, floats in IEEE total order); fault if it is empty";
            0xA4 Max { dst: Reg, a: Reg } [custom] any "R[dst] := the first greatest element of the list R[a], in the order of `Min`; fault if it is empty";
            0xA5 Sort { a: Reg } [custom] any "sort the list R[a] in the order of `Min`; a shared list is copied first";
            0xA6 SortBy { a: Reg, i: Count } [custom] any "sort the list of records R[a] by field i, in the order of `Min`, records with equal keys kept in their order (stable); a shared list is copied first";
            0xA7 Slice { dst: Reg, a: Reg, i: Reg } [custom] any "R[dst] := a new list of the type of R[a] holding R[a][R[i]..R[i+1]]; fault unless 0 <= R[i] <= R[i+1] <= len(R[a]), or past the memory limit";
            // ---- bounded maps: pairs in key order (ints, strings bytewise, enums)
            0xA8 MapGet { dst: Reg, a: Reg, k: Reg } [custom] any "R[dst] := the value at key R[k] of the map R[a]; fault if there is none";
            0xA9 MapGetOr { dst: Reg, a: Reg, k: Reg } [custom] any "R[dst] := the value at key R[k] of the map R[a] if there is one, else R[dst] is left as it is (the default)";
            0xAA MapInsert { a: Reg, k: Reg, v: Reg } [custom] any "the map R[a] at key R[k] := R[v], a pair added in key order if the key is new; fault if it is new and the map is full, or past the memory limit; a shared map is copied first";
            0xAB MapRemove { dst: Reg, a: Reg, k: Reg } [custom] any "R[dst] := whether the map R[a] had key R[k], whose pair is removed; a shared map is copied first";
            0xAC MapHas { dst: Reg, a: Reg, k: Reg } [custom] any "R[dst] := whether the map R[a] has key R[k]";
            // ---- a record element read by its fields
            0xAD Unpack { dst: Reg, a: Reg, i: Reg } [custom] any "R[dst+k] := field k of the record R[a][R[i]], for each of its n fields (`let p = xs[i]` where p is read only by its fields: no record is shared or made); fault unless 0 <= R[i] < len(R[a])";
        }
    };
}

/// What a register holds, as the instruction table's signatures name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RegKind {
    /// An `int`, `bool`, `duration` or `time` (and an enum's variant).
    Int,
    /// A `float`.
    Float,
    /// A `string`.
    Str,
    /// A bounded loop's trip counter (`LoopInit`): no other instruction
    /// may read or copy it.
    Counter,
}

/// Where an instruction may appear: the verifier's placement rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Place {
    /// In any function.
    Any,
    /// Only in behaviour bodies (it may block the thread).
    Behaviour,
    /// Only in handlers (behaviour operations).
    Handler,
    /// Only in detectors.
    Detector,
    /// Not in detectors or plain functions (they are called from anywhere,
    /// and a detector's only output is its own event).
    Emitter,
}

/// The register types an instruction reads and writes, as its row in
/// the table states them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SigInfo {
    /// Fixed kinds: the registers named read these kinds, then the ones
    /// named in `writes` hold these.
    Fixed {
        /// The operands read, with the kind each must hold.
        reads: &'static [(&'static str, RegKind)],
        /// The operands written, with the kind each then holds.
        writes: &'static [(&'static str, RegKind)],
    },
    /// The kinds depend on the module's tables (a global's type, a
    /// callee's parameters, a record's fields): the verifier types it.
    Custom,
}

/// One instruction's fixed signature with its registers filled in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Signature {
    /// The registers read and the kind each must hold; `reads[..n]`.
    pub reads: [(u8, RegKind); 3],
    /// How many of `reads` are used.
    pub n: u8,
    /// The register written, and the kind it then holds.
    pub write: Option<(u8, RegKind)>,
}

macro_rules! signature {
    (custom) => { None };
    ($($rf:ident : $rk:ident),* => $($wf:ident : $wk:ident)?) => {{
        #[allow(unused_mut)]
        let mut sig = Signature { reads: [(0, RegKind::Int); 3], n: 0, write: None };
        $( sig.reads[sig.n as usize] = ($rf.0, RegKind::$rk); sig.n += 1; )*
        $( sig.write = Some(($wf.0, RegKind::$wk)); )?
        Some(sig)
    }};
}

macro_rules! sig_info {
    (custom) => { SigInfo::Custom };
    ($($rf:ident : $rk:ident),* => $($wf:ident : $wk:ident)?) => {
        SigInfo::Fixed {
            reads: &[ $( (stringify!($rf), RegKind::$rk) ),* ],
            writes: &[ $( (stringify!($wf), RegKind::$wk) )? ],
        }
    };
}

macro_rules! place {
    (any) => {
        Place::Any
    };
    (behaviour) => {
        Place::Behaviour
    };
    (handler) => {
        Place::Handler
    };
    (detector) => {
        Place::Detector
    };
    (emitter) => {
        Place::Emitter
    };
}

/// `flag!(term f1 f2 …)`: whether `term` is among the row's flags.
macro_rules! flag {
    (term term $($rest:ident)*) => { true };
    (block block $($rest:ident)*) => { true };
    ($want:ident) => { false };
    ($want:ident $other:ident $($rest:ident)*) => { flag!($want $($rest)*) };
}

macro_rules! define_instr {
    ($( $code:literal $name:ident { $($field:ident : $ty:ident),* }
        [ $($sig:tt)* ] $place:ident $($flag:ident)* $effect:literal; )*) => {
        /// One instruction. Its encoding is [`Instr::encode`].
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        // The operands are named in the table and in spec/bytecode.md.
        #[allow(missing_docs)]
        pub enum Instr {
            $( #[doc = $effect] $name { $($field: $ty),* }, )*
        }

        /// A row of the instruction table.
        #[derive(Clone, Copy, Debug)]
        pub struct OpInfo {
            /// The opcode byte.
            pub code: u8,
            /// The mnemonic.
            pub name: &'static str,
            /// The operands, by name and kind, in encoding order.
            pub operands: &'static [(&'static str, OperandKind)],
            /// The register kinds it reads and writes.
            pub sig: SigInfo,
            /// Where it may appear.
            pub place: Place,
            /// Control never falls through to the next instruction.
            pub term: bool,
            /// It may block the thread (only in behaviour bodies).
            pub block: bool,
            /// What it does, in words (spec/bytecode.md's table).
            pub effect: &'static str,
        }

        /// The instruction table, in opcode order.
        pub const OPS: &[OpInfo] = &[
            $( OpInfo {
                code: $code,
                name: stringify!($name),
                operands: &[ $( (stringify!($field), $ty(0).operand().kind()) ),* ],
                sig: sig_info!($($sig)*),
                place: place!($place),
                term: flag!(term $($flag)*),
                block: flag!(block $($flag)*),
                effect: $effect,
            }, )*
        ];

        impl Instr {
            /// The opcode byte.
            pub fn opcode(&self) -> u8 {
                match self { $( Instr::$name { .. } => $code, )* }
            }

            /// The mnemonic.
            pub fn name(&self) -> &'static str {
                match self { $( Instr::$name { .. } => stringify!($name), )* }
            }

            /// Whether control never falls through to the next instruction.
            pub fn is_terminator(&self) -> bool {
                match self { $( Instr::$name { .. } => flag!(term $($flag)*), )* }
            }

            /// Whether the instruction may block the thread (not allowed in
            /// bounded bodies).
            pub fn may_block(&self) -> bool {
                match self { $( Instr::$name { .. } => flag!(block $($flag)*), )* }
            }

            /// Where it may appear.
            pub fn place(&self) -> Place {
                match self { $( Instr::$name { .. } => place!($place), )* }
            }

            /// Its fixed signature with its registers, or `None` where the
            /// verifier types it from the module's tables.
            #[allow(unused_variables)]
            pub fn signature(&self) -> Option<Signature> {
                match *self {
                    $( Instr::$name { $($field),* } => signature!($($sig)*), )*
                }
            }

            /// The relative jump offset, if this is a jump (an operand of
            /// kind `Jump` or `ShortJump`).
            #[allow(unused_variables)]
            pub fn jump_offset(&self) -> Option<i32> {
                match *self {
                    $( Instr::$name { $($field),* } => {
                        $( match $field.operand() {
                            Operand::Jump(o) => return Some(o as i32),
                            Operand::ShortJump(o) => return Some(o as i32),
                            _ => {}
                        } )*
                        None
                    } )*
                }
            }

            /// This jump with its offset set to `off`; `None` when it is not
            /// a jump or `off` does not fit its operand.
            #[allow(unused_mut)]
            pub fn with_jump_offset(&self, off: i32) -> Option<Instr> {
                self.jump_offset()?;
                match *self {
                    $( Instr::$name { $(mut $field),* } => {
                        $( if matches!(
                            $field.operand().kind(),
                            OperandKind::Jump | OperandKind::ShortJump
                        ) {
                            $field = $ty(TryFrom::try_from(off).ok()?);
                        } )*
                        Some(Instr::$name { $($field),* })
                    } )*
                }
            }

            /// The 32-bit word: opcode in bits 0..8, operands upward.
            #[allow(unused_mut, unused_assignments)]
            pub fn encode(&self) -> u32 {
                match *self {
                    $( Instr::$name { $($field),* } => {
                        let mut word = $code as u32;
                        let mut shift = 8u32;
                        $( word |= $field.to_bits() << shift; shift += $ty::BITS; )*
                        let _ = shift;
                        word
                    } )*
                }
            }

            /// Decodes a word; `None` for an unknown opcode or stray bits
            /// above the operands.
            #[allow(unused_mut, unused_assignments)]
            pub fn decode(word: u32) -> Option<Instr> {
                let op = (word & 0xFF) as u8;
                match op {
                    $( $code => {
                        let mut shift = 8u32;
                        $( let $field = $ty::from_bits((word >> shift) & ((1u32 << $ty::BITS) - 1)); shift += $ty::BITS; )*
                        let _ = shift;
                        if shift < 32 && (word >> shift) != 0 {
                            return None;
                        }
                        Some(Instr::$name { $($field),* })
                    } )*
                    _ => None,
                }
            }

            /// Every operand with its name, in table order.
            pub fn operands(&self) -> Vec<(&'static str, Operand)> {
                match *self {
                    $( Instr::$name { $($field),* } => vec![ $( (stringify!($field), $field.operand()) ),* ], )*
                }
            }
        }
    };
}

for_each_op!(define_instr);

impl fmt::Display for Operand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Operand::Reg(r) => write!(f, "r{r}"),
            Operand::Const(k) => write!(f, "k{k}"),
            Operand::Func(x) => write!(f, "fn{x}"),
            Operand::Native(x) => write!(f, "native{x}"),
            Operand::Extern(x) => write!(f, "extern{x}"),
            Operand::Event(x) => write!(f, "@{x}"),
            Operand::Behaviour(x) => write!(f, "${x}"),
            Operand::Global(x) => write!(f, "g{x}"),
            Operand::Sensor(x) => write!(f, "s{x}"),
            Operand::Site(x) => write!(f, "w{x}"),
            Operand::Jump(x) => write!(f, "{x:+}"),
            Operand::ShortJump(x) => write!(f, "{x:+}"),
            Operand::Imm8(x) => write!(f, "{x}"),
            Operand::Imm16(x) => write!(f, "{x}"),
            Operand::Count(x) => write!(f, "{x}"),
            Operand::Type(x) => write!(f, "t{x}"),
            Operand::Trips(x) => write!(f, "{x}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use crate::prelude::*;

    #[test]
    fn an_instruction_is_four_bytes_in_memory_and_on_disk() {
        assert_eq!(core::mem::size_of::<Instr>(), 4);
    }

    #[test]
    fn the_flag_columns_read_as_written() {
        let row = |name: &str| OPS.iter().find(|o| o.name == name).expect(name);
        let terms: Vec<&str> = OPS.iter().filter(|o| o.term).map(|o| o.name).collect();
        assert_eq!(terms, ["Jmp", "Ret", "RetNone", "Switch"]);
        let blocks: Vec<&str> = OPS.iter().filter(|o| o.block).map(|o| o.name).collect();
        assert_eq!(
            blocks,
            [
                "CallAsync",
                "CallAsyncWithin",
                "Wait",
                "WaitTick",
                "WaitSensor"
            ]
        );
        // Blocking is only for behaviour bodies.
        for op in OPS.iter().filter(|o| o.block) {
            assert_eq!(op.place, Place::Behaviour, "{}", op.name);
        }
        assert_eq!(row("Edge").place, Place::Detector);
        assert_eq!(row("Join").place, Place::Handler);
        assert_eq!(row("Emit").place, Place::Emitter);
        let add = Instr::AddF {
            dst: Reg(3),
            a: Reg(1),
            b: Reg(2),
        };
        let sig = add.signature().expect("fixed");
        assert_eq!(
            &sig.reads[..sig.n as usize],
            &[(1, RegKind::Float), (2, RegKind::Float)]
        );
        assert_eq!(sig.write, Some((3, RegKind::Float)));
        assert_eq!(
            Instr::Call {
                f: FuncIdx(0),
                base: Reg(0)
            }
            .signature(),
            None
        );
        // Every operand the table names in a fixed signature is a register.
        for op in OPS {
            if let SigInfo::Fixed { reads, writes } = op.sig {
                for (name, _) in reads.iter().chain(writes) {
                    let kind = op.operands.iter().find(|(n, _)| n == name).map(|x| x.1);
                    assert_eq!(kind, Some(OperandKind::Reg), "{}.{name}", op.name);
                }
            }
        }
    }

    #[test]
    fn jumps_are_the_rows_with_a_jump_operand() {
        let jumps: Vec<&str> = OPS
            .iter()
            .filter(|o| {
                o.operands
                    .iter()
                    .any(|(_, k)| matches!(k, OperandKind::Jump | OperandKind::ShortJump))
            })
            .map(|o| o.name)
            .collect();
        assert_eq!(
            jumps,
            [
                "Jmp",
                "JmpIf",
                "JmpIfNot",
                "JmpLtI",
                "ForLoop",
                "LoopBack",
                "JmpNeImm",
                "JmpEqImm",
                "JmpGeImm",
                "JmpLeImm",
                "JmpLtF",
                "JmpNotLtF"
            ]
        );
        for op in OPS {
            let i = Instr::decode(op.code as u32).expect("decodes");
            assert_eq!(
                i.jump_offset().is_some(),
                jumps.contains(&op.name),
                "{}",
                op.name
            );
        }
    }

    #[test]
    fn opcodes_are_unique_and_sorted() {
        for w in OPS.windows(2) {
            assert!(w[0].code < w[1].code, "{} and {}", w[0].name, w[1].name);
        }
    }

    #[test]
    fn operands_fit_in_24_bits() {
        for op in OPS {
            let bits: u32 = op
                .operands
                .iter()
                .map(|(_, k)| match k {
                    OperandKind::Reg
                    | OperandKind::Imm8
                    | OperandKind::ShortJump
                    | OperandKind::Count => 8,
                    _ => 16,
                })
                .sum();
            assert!(bits <= 24, "{} needs {bits} bits", op.name);
        }
    }

    #[test]
    fn encode_decode_round_trips() {
        let samples = [
            Instr::Move {
                dst: Reg(1),
                src: Reg(255),
            },
            Instr::LoadI {
                dst: Reg(7),
                imm: Imm16(-32768),
            },
            Instr::JmpLtI {
                a: Reg(1),
                b: Reg(2),
                off: ShortJump(-128),
            },
            Instr::Jmp { off: Jump(-1) },
            Instr::Call {
                f: FuncIdx(65535),
                base: Reg(9),
            },
            Instr::RetNone {},
            Instr::Edge {
                r: Reg(3),
                site: SiteIdx(12),
            },
        ];
        for i in samples {
            assert_eq!(Instr::decode(i.encode()), Some(i), "{i:?}");
        }
    }

    #[test]
    fn unknown_opcodes_and_stray_bits_are_rejected() {
        assert_eq!(Instr::decode(0xFF), None);
        // RetNone has no operands: any bit above the opcode is stray.
        let ret_none = Instr::RetNone {}.encode();
        assert_eq!(Instr::decode(ret_none | 0x100), None);
        // Move uses 16 operand bits; bits 24..32 must be zero.
        let mv = Instr::Move {
            dst: Reg(1),
            src: Reg(2),
        }
        .encode();
        assert_eq!(Instr::decode(mv | 1 << 24), None);
    }

    #[test]
    fn every_opcode_decodes_from_some_word() {
        for op in OPS {
            let i = Instr::decode(op.code as u32).expect("zero operands decode");
            assert_eq!(i.opcode(), op.code);
            assert_eq!(i.name(), op.name);
            assert_eq!(i.operands().len(), op.operands.len());
        }
    }
}
