//! `csv_sink`: writes feature frames as CSV, a drop-in for openSMILE's LLD CSV.

use std::io::Write;

use ggflow_core::{
    time::seconds, AtomicFile, BuildContext, Committer, ElementType, Emitter, Item, Micros, Node, NodeError, NodeKind,
    Payload, PortSpec, Ports, Rate,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CsvSinkParams {
    /// The file to write (usually `"$output"`); it appears only once complete.
    pub path: String,
    /// Name of the first column, the frame start in seconds.
    pub time_column: String,
    /// Field separator (one character).
    pub delimiter: char,
}

impl Default for CsvSinkParams {
    fn default() -> Self {
        CsvSinkParams { path: String::new(), time_column: "frameTime".into(), delimiter: ',' }
    }
}

pub struct CsvSinkNode {
    params: CsvSinkParams,
    committer: Committer,
    file: Option<AtomicFile>,
    columns: Option<std::sync::Arc<[String]>>,
    rows: u64,
    last_time: Micros,
    line: String,
    number: ryu::Buffer,
}

impl NodeKind for CsvSinkNode {
    type Params = CsvSinkParams;
    const KIND: &'static str = "csv_sink";
    const DOC: &'static str = "Writes feature frames to a CSV file (time column + one column per feature), atomically.";
    const OUTPUT_EXTENSION: Option<&'static str> = Some("csv");

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new("features", ElementType::Features, Rate::AsInput, "rows to write")],
            outputs: vec![],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        0
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        let mut problems = Vec::new();
        if matches!(params.delimiter, '"' | '\n' | '\r') || params.delimiter.is_alphanumeric() {
            problems.push(("delimiter", format!("{:?} cannot separate CSV fields", params.delimiter)));
        }
        if params.time_column.is_empty() {
            problems.push(("time_column", "must not be empty".to_string()));
        }
        problems
    }

    fn build(params: Self::Params, ctx: &BuildContext) -> Result<Self, NodeError> {
        let file = AtomicFile::create(&params.path)?;
        Ok(CsvSinkNode {
            params,
            committer: ctx.committer(),
            file: Some(file),
            columns: None,
            rows: 0,
            last_time: 0,
            line: String::new(),
            number: ryu::Buffer::new(),
        })
    }
}

impl CsvSinkNode {
    fn write_line(&mut self) -> Result<(), NodeError> {
        let Some(file) = self.file.as_mut() else { return Ok(()) };
        file.writer().write_all(self.line.as_bytes()).map_err(|e| NodeError::io(file.path(), e))
    }

    fn write_header(&mut self, columns: &[String]) -> Result<(), NodeError> {
        use std::fmt::Write as _;
        self.line.clear();
        self.line.push_str(&self.params.time_column);
        for c in columns {
            let _ = write!(self.line, "{}{c}", self.params.delimiter);
        }
        self.line.push('\n');
        self.write_line()
    }
}

impl Node for CsvSinkNode {
    fn on_item(&mut self, _: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        use std::fmt::Write as _;
        let Payload::Features(frame) = &item.payload else { return Ok(()) };
        match &self.columns {
            None => {
                self.write_header(&frame.columns)?;
                self.columns = Some(std::sync::Arc::clone(&frame.columns));
            }
            Some(columns) if **columns != *frame.columns => {
                return Err(NodeError::input(format!(
                    "feature columns changed mid-stream at {} s: {} columns, then {}",
                    seconds(item.time),
                    columns.len(),
                    frame.columns.len()
                )));
            }
            Some(_) => {}
        }
        if frame.values.len() != frame.columns.len() {
            return Err(NodeError::Bug(format!("{} values for {} columns", frame.values.len(), frame.columns.len())));
        }
        self.line.clear();
        let _ = write!(self.line, "{}", seconds(item.time));
        for &v in &frame.values {
            self.line.push(self.params.delimiter);
            // The shortest digits that read back as the same f32 (exponent form for very
            // small or large values, like openSMILE's `%e`); NaN and inf as `Display` writes them.
            if v.is_finite() {
                self.line.push_str(self.number.format_finite(v));
            } else {
                let _ = write!(self.line, "{v}");
            }
        }
        self.line.push('\n');
        self.write_line()?;
        self.rows += 1;
        self.last_time = item.time;
        Ok(())
    }

    fn finish(&mut self, _: &mut Emitter) -> Result<(), NodeError> {
        if self.rows == 0 {
            // A file with a header and nothing under it would pass for a result: the input was
            // shorter than one analysis frame. Nothing is written.
            return Err(NodeError::input(format!(
                "{}: no rows to write: the input is shorter than one analysis frame",
                self.params.path
            )));
        }
        if let Some(file) = self.file.take() {
            self.committer.commit(file)?;
        }
        Ok(())
    }

    fn media_seconds(&self) -> Option<f64> {
        Some(seconds(self.last_time))
    }
}
