//! The backend names: the page's choice for file analysis (`auto`, `webgpu`, `cpu`) and where
//! it runs (`webgpu` or `cpu`), one enum for both. The lowercase strings are what the page
//! shows and what `select[data-testid="backend-select"]`'s options carry (the browser tests
//! read them), and what the messages between page and worker carry (serde). The policy that
//! turns a choice into a backend is [`crate::gpu::decide`].

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// A backend of file analysis, or the choice of one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// WebGPU on a hardware adapter, else the CPU (a choice only, the page's default).
    #[default]
    Auto,
    /// burn's wgpu runtime on the browser's WebGPU (the `web/gpu` worker).
    WebGpu,
    /// burn's flex backend compiled to wasm.
    Cpu,
}

impl Backend {
    /// The choices, in the order the page offers them.
    pub const ALL: [Backend; 3] = [Backend::Auto, Backend::WebGpu, Backend::Cpu];

    /// The name shown, offered and sent: `auto`, `webgpu` or `cpu`.
    pub fn as_str(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::WebGpu => "webgpu",
            Backend::Cpu => "cpu",
        }
    }

    /// Where file analysis runs: WebGPU or the CPU.
    pub fn running_on(gpu: bool) -> Self {
        if gpu {
            Backend::WebGpu
        } else {
            Backend::Cpu
        }
    }
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Backend {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Backend::ALL
            .into_iter()
            .find(|b| b.as_str() == s)
            .ok_or_else(|| format!("unknown backend {s:?} (auto, webgpu or cpu)"))
    }
}

/// Compares with a backend's name (`Backend::Cpu == "cpu"`).
impl PartialEq<&str> for Backend {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_print_and_serialize_alike() {
        for (b, s) in [(Backend::Auto, "auto"), (Backend::WebGpu, "webgpu"), (Backend::Cpu, "cpu")] {
            assert_eq!(b.as_str(), s);
            assert_eq!(b.to_string(), s);
            assert_eq!(s.parse::<Backend>(), Ok(b));
            assert_eq!(serde_json::to_string(&b).ok(), Some(format!("\"{s}\"")));
            assert_eq!(serde_json::from_str::<Backend>(&format!("\"{s}\"")).ok(), Some(b));
        }
        assert!("gpu".parse::<Backend>().is_err());
        assert!("WebGPU".parse::<Backend>().is_err());
        assert!(serde_json::from_str::<Backend>("\"gpu\"").is_err());
        assert_eq!(Backend::default(), Backend::Auto);
        assert_eq!((Backend::running_on(true), Backend::running_on(false)), (Backend::WebGpu, Backend::Cpu));
    }
}
