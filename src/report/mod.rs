//! Writing results up: tables (Markdown, HTML, CSV) and self-contained HTML pages with the
//! figures embedded, so `report.md` and `report.html` need nothing beside them.

pub mod escape;
pub mod html;
pub mod table;
