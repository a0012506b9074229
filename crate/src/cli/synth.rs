//! `biseld synth` (being built; see the data issue).

#[derive(Debug, clap::Args)]
pub struct Args {}

pub fn run(_a: Args) -> anyhow::Result<()> {
    anyhow::bail!("`biseld synth` is not built yet")
}
