//! What an acceptance check reports while it runs: its criteria (pass, fail or not
//! applicable, with the measured value and the threshold), its tables and its figures, for
//! `armlab check` to write into the report.

/// One criterion of an acceptance check.
#[derive(Clone, Debug, PartialEq)]
pub struct Criterion {
    /// The check it belongs to (cp1, cp2, …; set by `armlab check`).
    pub check: String,
    /// What is checked.
    pub name: String,
    /// Passed, failed, or not applicable here (None: e.g. no vendor solver in the simulator).
    pub pass: Option<bool>,
    /// The measured value, with its unit.
    pub measured: String,
    /// The threshold, with its unit.
    pub threshold: String,
    /// What it means, for people.
    pub meaning: String,
}

impl Criterion {
    /// `PASS name: measured (threshold) — meaning`.
    pub fn line(&self) -> String {
        let verdict = match self.pass {
            Some(true) => "PASS",
            Some(false) => "FAIL",
            None => "SKIP",
        };
        let mut l = format!(
            "{verdict} {}: {} (wanted {})",
            self.name, self.measured, self.threshold
        );
        if !self.meaning.is_empty() {
            l.push_str(" — ");
            l.push_str(&self.meaning);
        }
        l
    }
}

/// A table for a check's report.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportTable {
    /// Its title.
    pub title: String,
    /// Column names.
    pub header: Vec<String>,
    /// Rows of cells.
    pub rows: Vec<Vec<String>>,
}

impl ReportTable {
    /// The bytes of its text (title, header and cells): what a run's tables are limited by.
    pub fn text_bytes(&self) -> usize {
        let cells = |r: &Vec<String>| r.iter().map(String::len).sum::<usize>();
        self.title.len() + cells(&self.header) + self.rows.iter().map(cells).sum::<usize>()
    }
}

/// A check's report as the task builds it.
#[derive(Clone, Debug, Default)]
pub struct Report {
    criteria: Vec<Criterion>,
    tables: Vec<ReportTable>,
    /// Figure files (in the check's data folder) with their captions, in the order given.
    figures: Vec<(String, String)>,
}

impl Report {
    /// The criteria, in the order reported.
    pub fn criteria(&self) -> &[Criterion] {
        &self.criteria
    }

    /// Adds a criterion.
    pub fn add_criterion(&mut self, c: Criterion) {
        self.criteria.push(c);
    }

    /// How many criteria passed, failed and were not applicable.
    pub fn tally(&self) -> (usize, usize, usize) {
        let count = |want: Option<bool>| self.criteria.iter().filter(|c| c.pass == want).count();
        (count(Some(true)), count(Some(false)), count(None))
    }

    /// The tables, in the order reported.
    pub fn tables(&self) -> &[ReportTable] {
        &self.tables
    }

    /// The bytes of text the tables hold (what a run's tables are limited by).
    pub fn table_bytes(&self) -> usize {
        self.tables.iter().map(ReportTable::text_bytes).sum()
    }

    /// Adds a table.
    pub fn add_table(&mut self, t: ReportTable) {
        self.tables.push(t);
    }

    /// The figures (file in the check's data folder, caption), in the order named.
    pub fn figures(&self) -> &[(String, String)] {
        &self.figures
    }

    /// Names a figure file with its caption; naming a file again moves it to the end with the
    /// new caption.
    pub fn name_figure(&mut self, file: String, caption: String) {
        self.figures.retain(|(f, _)| *f != file);
        self.figures.push((file, caption));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn criterion(name: &str, pass: Option<bool>) -> Criterion {
        Criterion {
            check: "cp1".into(),
            name: name.into(),
            pass,
            measured: "0.1 mm".into(),
            threshold: "≤ 1 mm".into(),
            meaning: String::new(),
        }
    }

    #[test]
    fn tally_and_lines() {
        let mut r = Report::default();
        r.add_criterion(criterion("a", Some(true)));
        r.add_criterion(criterion("b", Some(false)));
        r.add_criterion(criterion("c", None));
        r.add_criterion(criterion("d", Some(true)));
        assert_eq!(r.tally(), (2, 1, 1));
        assert_eq!(r.criteria()[1].line(), "FAIL b: 0.1 mm (wanted ≤ 1 mm)");
    }

    #[test]
    fn a_figure_named_again_keeps_one_entry_with_the_new_caption() {
        let mut r = Report::default();
        r.name_figure("a.png".into(), "first".into());
        r.name_figure("b.png".into(), "b".into());
        r.name_figure("a.png".into(), "second".into());
        assert_eq!(
            r.figures(),
            [
                ("b.png".to_string(), "b".to_string()),
                ("a.png".into(), "second".into())
            ]
        );
    }

    #[test]
    fn table_bytes_count_title_header_and_cells() {
        let mut r = Report::default();
        r.add_table(ReportTable {
            title: "ab".into(),
            header: vec!["c".into()],
            rows: vec![vec!["de".into()], vec!["f".into()]],
        });
        assert_eq!(r.table_bytes(), 6);
    }
}
