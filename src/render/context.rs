//! The GPU context: one wgpu instance, adapter, device and queue, created once, offscreen only.
//!
//! The adapter is chosen at run time from an [`AdapterPreference`]: a hardware GPU where there
//! is one, else Mesa's software Vulkan driver (lavapipe), else OpenGL (which on a machine
//! without a GPU is Mesa's llvmpipe through EGL, headless).

use std::fmt;
use std::str::FromStr;

use serde::Serialize;

use super::RenderError;

/// Environment variable read by [`AdapterPreference::from_env`]: the default adapter of the
/// command-line tool (and of tests and benchmarks). The library never reads it on its own; the
/// choice reaches the renderer as a value.
pub const ADAPTER_ENV: &str = "PIXYTRACK_ADAPTER";

/// The Debian packages that provide the software drivers used when there is no GPU.
pub const SOFTWARE_DRIVER_PACKAGES: &str =
    "mesa-vulkan-drivers libvulkan1 libegl1 libegl-mesa0 libgl1-mesa-dri";

/// Which kind of adapter to render with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AdapterPreference {
    /// A hardware GPU where there is one, else lavapipe, else GL.
    #[default]
    Auto,
    /// A hardware GPU (Vulkan, Metal or DX12 first, then GL); fails if there is none.
    Hardware,
    /// Mesa's software Vulkan driver (lavapipe), Debian package `mesa-vulkan-drivers`.
    Lavapipe,
    /// The OpenGL (ES) backend through EGL, whatever device it runs on.
    Gl,
}

impl AdapterPreference {
    /// All accepted spellings, for help texts.
    pub const VALUES: &'static str = "auto, hardware, lavapipe, gl";

    /// Reads [`ADAPTER_ENV`]; unset or empty means [`AdapterPreference::Auto`]. For front
    /// ends, once at start-up; nothing in the library calls it.
    pub fn from_env() -> Result<Self, RenderError> {
        match std::env::var(ADAPTER_ENV) {
            Ok(s) if !s.trim().is_empty() => s.parse().map_err(|e: RenderError| match e {
                RenderError::BadAdapterPreference { value, .. } => {
                    RenderError::BadAdapterPreference {
                        value,
                        origin: ADAPTER_ENV.to_string(),
                    }
                }
                other => other,
            }),
            _ => Ok(Self::Auto),
        }
    }

    /// The preference from a command-line flag if given, else from [`ADAPTER_ENV`].
    pub fn resolve(flag: Option<&str>) -> Result<Self, RenderError> {
        match flag {
            Some(s) => s.parse(),
            None => Self::from_env(),
        }
    }
}

impl FromStr for AdapterPreference {
    type Err = RenderError;

    /// Case-insensitive; also accepts `hw`/`gpu`, `vulkan-software`/`software`, `gles`/`opengl`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" => Ok(Self::Auto),
            "hardware" | "hw" | "gpu" => Ok(Self::Hardware),
            "lavapipe" | "vulkan-software" | "software" => Ok(Self::Lavapipe),
            "gl" | "gles" | "opengl" => Ok(Self::Gl),
            _ => Err(RenderError::BadAdapterPreference {
                value: s.to_string(),
                origin: "--adapter".to_string(),
            }),
        }
    }
}

impl fmt::Display for AdapterPreference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Auto => "auto",
            Self::Hardware => "hardware",
            Self::Lavapipe => "lavapipe",
            Self::Gl => "gl",
        })
    }
}

/// What was picked, for log headers and run summaries.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct AdapterInfo {
    /// Adapter name, e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`.
    pub name: String,
    /// wgpu backend: `vulkan`, `gl`, `metal`, `dx12`.
    pub backend: String,
    /// Driver name, e.g. `llvmpipe`.
    pub driver: String,
    /// Driver version string.
    pub driver_info: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu` or `Other`.
    pub device_type: String,
}

impl AdapterInfo {
    fn from_wgpu(info: &wgpu::AdapterInfo) -> Self {
        Self {
            name: info.name.clone(),
            backend: info.backend.to_str().to_string(),
            driver: info.driver.clone(),
            driver_info: info.driver_info.clone(),
            device_type: format!("{:?}", info.device_type),
        }
    }
}

impl fmt::Display for AdapterInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}, {}, driver {} {})",
            self.name, self.backend, self.device_type, self.driver, self.driver_info
        )
    }
}

/// The one GPU context of a process: device and queue of the chosen adapter.
pub struct GpuContext {
    /// Kept alive for the lifetime of the device.
    _instance: wgpu::Instance,
    pub(crate) adapter: wgpu::Adapter,
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    info: AdapterInfo,
}

impl fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GpuContext")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

fn is_hardware(info: &wgpu::AdapterInfo) -> bool {
    matches!(
        info.device_type,
        wgpu::DeviceType::DiscreteGpu
            | wgpu::DeviceType::IntegratedGpu
            | wgpu::DeviceType::VirtualGpu
    )
}

fn is_lavapipe(info: &wgpu::AdapterInfo) -> bool {
    info.backend == wgpu::Backend::Vulkan
        && (info.device_type == wgpu::DeviceType::Cpu
            || info.name.to_ascii_lowercase().contains("llvmpipe"))
}

/// Rank of a hardware adapter: discrete first, then integrated, then virtual.
fn hardware_rank(info: &wgpu::AdapterInfo) -> u8 {
    match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        _ => 2,
    }
}

fn new_instance(backends: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    // No validation layers: they are slow and not needed for offscreen rendering; the
    // WGPU_* environment variables can still turn them on.
    desc.flags = wgpu::InstanceFlags::empty().with_env();
    wgpu::Instance::new(desc)
}

fn enumerate(instance: &wgpu::Instance, backends: wgpu::Backends) -> Vec<wgpu::Adapter> {
    pollster::block_on(instance.enumerate_adapters(backends))
}

impl GpuContext {
    /// Creates the context for `preference`. Fails with one clear line when no adapter fits,
    /// naming the Debian packages of the software drivers.
    pub fn new(preference: AdapterPreference) -> Result<Self, RenderError> {
        let (instance, adapter) = pick_adapter(preference)?;
        let wgpu_info = adapter.get_info();
        let info = AdapterInfo::from_wgpu(&wgpu_info);
        let desc = wgpu::DeviceDescriptor {
            label: Some("pixytrack"),
            required_features: wgpu::Features::empty(),
            // Everything the adapter offers, so that large floor textures fit where they can.
            required_limits: adapter.limits(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        };
        let (device, queue) =
            pollster::block_on(adapter.request_device(&desc)).map_err(|source| {
                RenderError::Device {
                    adapter: info.to_string(),
                    source,
                }
            })?;
        // Errors are caught by error scopes around each operation; anything that escapes them
        // must not abort the process.
        device.on_uncaptured_error(std::sync::Arc::new(|e| {
            eprintln!("pixytrack render: uncaptured GPU error: {e}");
        }));
        Ok(Self {
            _instance: instance,
            adapter,
            device,
            queue,
            info,
        })
    }

    /// Adapter description for logs and summaries.
    pub fn info(&self) -> &AdapterInfo {
        &self.info
    }
}

fn pick_adapter(
    preference: AdapterPreference,
) -> Result<(wgpu::Instance, wgpu::Adapter), RenderError> {
    let primary = wgpu::Backends::PRIMARY;
    let mut seen: Vec<String> = Vec::new();
    let describe = |a: &wgpu::Adapter| {
        let i = a.get_info();
        format!("{} [{} {:?}]", i.name, i.backend.to_str(), i.device_type)
    };

    let best_hardware = |adapters: &[wgpu::Adapter]| -> Option<wgpu::Adapter> {
        adapters
            .iter()
            .filter(|a| is_hardware(&a.get_info()))
            .min_by_key(|a| hardware_rank(&a.get_info()))
            .cloned()
    };

    if matches!(
        preference,
        AdapterPreference::Auto | AdapterPreference::Hardware | AdapterPreference::Lavapipe
    ) {
        let instance = new_instance(primary);
        let adapters = enumerate(&instance, primary);
        seen.extend(adapters.iter().map(describe));
        if preference != AdapterPreference::Lavapipe {
            if let Some(a) = best_hardware(&adapters) {
                return Ok((instance, a));
            }
        }
        let lavapipe = adapters
            .iter()
            .find(|a| is_lavapipe(&a.get_info()))
            .cloned();
        if preference == AdapterPreference::Lavapipe {
            if let Some(a) = lavapipe {
                return Ok((instance, a));
            }
            return Err(no_adapter(preference, &seen));
        }
        // Auto or Hardware: a hardware GPU reachable only through GL still beats lavapipe.
        let gl = new_instance(wgpu::Backends::GL);
        let gl_adapters = enumerate(&gl, wgpu::Backends::GL);
        seen.extend(gl_adapters.iter().map(describe));
        if let Some(a) = best_hardware(&gl_adapters) {
            return Ok((gl, a));
        }
        if preference == AdapterPreference::Hardware {
            return Err(no_adapter(preference, &seen));
        }
        if let Some(a) = lavapipe {
            return Ok((instance, a));
        }
        if let Some(a) = gl_adapters.into_iter().next() {
            return Ok((gl, a));
        }
        return Err(no_adapter(preference, &seen));
    }

    // Gl.
    let gl = new_instance(wgpu::Backends::GL);
    let gl_adapters = enumerate(&gl, wgpu::Backends::GL);
    seen.extend(gl_adapters.iter().map(describe));
    let pick = best_hardware(&gl_adapters).or_else(|| gl_adapters.into_iter().next());
    match pick {
        Some(a) => Ok((gl, a)),
        None => Err(no_adapter(preference, &seen)),
    }
}

fn no_adapter(preference: AdapterPreference, seen: &[String]) -> RenderError {
    RenderError::NoAdapter {
        preference,
        found: if seen.is_empty() {
            "none".to_string()
        } else {
            seen.join(", ")
        },
    }
}

/// Largest texture side every adapter allows, pixels: wgpu's default limit, which Vulkan,
/// Metal and DX12 adapters meet. The device is opened with its adapter's own (possibly larger)
/// limits, but a scenario that must run anywhere cannot count on more than this.
pub fn max_texture_side() -> u32 {
    wgpu::Limits::default().max_texture_dimension_2d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_preferences() {
        assert_eq!(
            "auto".parse::<AdapterPreference>().unwrap(),
            AdapterPreference::Auto
        );
        assert_eq!(
            "HW".parse::<AdapterPreference>().unwrap(),
            AdapterPreference::Hardware
        );
        assert_eq!(
            " Lavapipe ".parse::<AdapterPreference>().unwrap(),
            AdapterPreference::Lavapipe
        );
        assert_eq!(
            "opengl".parse::<AdapterPreference>().unwrap(),
            AdapterPreference::Gl
        );
        let err = "metal"
            .parse::<AdapterPreference>()
            .unwrap_err()
            .to_string();
        assert!(err.contains("metal") && err.contains("lavapipe"), "{err}");
    }

    #[test]
    fn flag_overrides_environment() {
        // The flag path never reads the environment.
        assert_eq!(
            AdapterPreference::resolve(Some("gl")).unwrap(),
            AdapterPreference::Gl
        );
        assert!(AdapterPreference::resolve(Some("nope")).is_err());
    }

    #[test]
    fn display_round_trips() {
        for p in [
            AdapterPreference::Auto,
            AdapterPreference::Hardware,
            AdapterPreference::Lavapipe,
            AdapterPreference::Gl,
        ] {
            assert_eq!(p.to_string().parse::<AdapterPreference>().unwrap(), p);
        }
    }
}
