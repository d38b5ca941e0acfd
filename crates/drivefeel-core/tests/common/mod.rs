//! Helpers shared by the integration tests (`mod common;` in a test file).

/// Line (1-based) of the first occurrence of `needle` in `src`.
pub fn line_of(src: &str, needle: &str) -> usize {
    let pos = src
        .find(needle)
        .unwrap_or_else(|| panic!("'{needle}' not in source"));
    src[..pos].matches('\n').count() + 1
}
