//! The figures of a report as they are written: each file name with its caption, for the report's list of figures.

use std::path::{Path, PathBuf};

/// A written figure: file name (relative to the report) and caption.
#[derive(Debug, Clone)]
pub struct Figure {
    pub file: String,
    pub caption: String,
}

/// Collects the figures written into one folder (`figures/` of the report), in the order they are written.
pub struct FigureList<'a> {
    dir: &'a Path,
    list: Vec<Figure>,
}

impl<'a> FigureList<'a> {
    /// An empty list of figures to be written into `dir`, which the report links as `figures/`.
    pub fn new(dir: &'a Path) -> FigureList<'a> {
        FigureList {
            dir,
            list: Vec::new(),
        }
    }

    /// Records the figure `name` with its caption and returns the path to write it to.
    pub fn path(&mut self, name: &str, caption: String) -> PathBuf {
        self.list.push(Figure {
            file: format!("figures/{name}"),
            caption,
        });
        self.dir.join(name)
    }

    /// The figures recorded so far.
    pub fn into_figures(self) -> Vec<Figure> {
        self.list
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_are_listed_in_order_relative_to_the_report() {
        let dir = Path::new("/out/figures");
        let mut list = FigureList::new(dir);
        assert_eq!(list.path("a.svg", "first".into()), dir.join("a.svg"));
        list.path("b.svg", "second".into());
        let figs = list.into_figures();
        assert_eq!(figs[0].file, "figures/a.svg");
        assert_eq!(figs[1].caption, "second");
    }
}
