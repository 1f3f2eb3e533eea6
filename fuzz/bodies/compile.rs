//! Bytes as source through the whole front end: it must never panic, and
//! every diagnostic must point inside the text and render.

/// One input, as the fuzz target and the regression test run it.
pub fn run(data: &[u8]) {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    let checked = rpl_compiler::check(src);
    for d in &checked.diagnostics {
        assert!(d.span.start <= d.span.end && d.span.end as usize <= src.len());
        assert!(
            src.is_char_boundary(d.span.start as usize)
                && src.is_char_boundary(d.span.end as usize)
        );
    }
    if let Some(d) = checked.diagnostics.first() {
        let _ = d.render_plain("fuzz.rpl", src);
    }
}
