//! `experiment.json`: the composed document with its source and shard, for
//! provenance and for `merge` (which checks that shards share it).

use super::{Context, Exporter, Finished, write_atomic};
use std::io;

/// The experiment record exporter.
pub struct Record;

impl Exporter for Record {
    fn owns(&self) -> &'static [&'static str] {
        &["experiment.json"]
    }
    fn begin(&mut self, ctx: &Context) -> io::Result<()> {
        let text = serde_json::to_string_pretty(ctx.record).map_err(io::Error::other)?;
        write_atomic(&ctx.dir.join("experiment.json"), text.as_bytes())
    }
    fn finish(&mut self, _ctx: &Context, _done: &Finished) -> io::Result<()> {
        Ok(())
    }
}
