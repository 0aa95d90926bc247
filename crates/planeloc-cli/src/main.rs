//! The `planeloc` command-line tool: simulate, segment, map, localize, evaluate.

fn main() {}
