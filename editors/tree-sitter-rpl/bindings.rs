//! RPL's tree-sitter grammar (`grammar.js`) for editors. The compiler's
//! own grammar (`compiler/src/grammar.lalrpop`) is the language's
//! contract; `tests/` checks this one against it on every program of the
//! repository.

use tree_sitter_language::LanguageFn;

extern "C" {
    fn tree_sitter_rpl() -> *const ();
}

/// The grammar, for `tree_sitter::Parser::set_language(&LANGUAGE.into())`.
// SAFETY: `tree_sitter_rpl` is the generated parser's constructor: it
// takes nothing and returns a pointer to a static `TSLanguage`, which is
// what `LanguageFn` wraps (tree-sitter's own bindings do exactly this).
pub const LANGUAGE: LanguageFn = unsafe { LanguageFn::from_raw(tree_sitter_rpl) };

/// The highlight query (`queries/highlights.scm`).
pub const HIGHLIGHTS_QUERY: &str = include_str!("queries/highlights.scm");

/// The node types, as tree-sitter generated them.
pub const NODE_TYPES: &str = include_str!("src/node-types.json");
