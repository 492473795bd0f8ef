//! Adapter and device selection: a real GPU where there is one, else Mesa's software
//! rasterisers (lavapipe through Vulkan, llvmpipe through GL/EGL). `WGPU_BACKEND=vulkan|gl`
//! pins a backend.

use std::fmt;

/// Why no device could be had.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter at all.
    #[error(
        "no graphics adapter found (tried {backends}).\n  \
         On a machine without a GPU install Mesa's software drivers, e.g. on Debian/Ubuntu:\n    \
         apt-get install mesa-vulkan-drivers libvulkan1     (Vulkan, lavapipe)\n    \
         apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri (GL, llvmpipe)\n  \
         WGPU_BACKEND=vulkan or WGPU_BACKEND=gl picks one backend.\n  wgpu says"
    )]
    NoAdapter {
        /// Backends tried.
        backends: String,
        /// wgpu's reason.
        source: wgpu::RequestAdapterError,
    },
    /// The adapter refused a device.
    #[error("the adapter {adapter} refused a device: {source}")]
    Device {
        /// Adapter description.
        adapter: String,
        /// wgpu's reason.
        source: wgpu::RequestDeviceError,
    },
}

/// What adapter a run uses, for printing.
#[derive(Debug, Clone, PartialEq)]
pub struct AdapterSummary {
    /// Adapter name, e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`.
    pub name: String,
    /// Backend, e.g. `Vulkan`.
    pub backend: String,
    /// Device type, e.g. `Cpu` (a software rasteriser) or `DiscreteGpu`.
    pub device_type: String,
    /// Driver and its version.
    pub driver: String,
    /// llvmpipe's rasteriser threads where they were set (`LP_NUM_THREADS`, which the
    /// command line sets to one more than the cores); `None` for other adapters or where
    /// unset (llvmpipe then starts one a core).
    pub raster_threads: Option<String>,
}

impl AdapterSummary {
    fn new(info: &wgpu::AdapterInfo) -> Self {
        Self {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
            raster_threads: if info.name.starts_with("llvmpipe") {
                std::env::var("LP_NUM_THREADS").ok()
            } else {
                None
            },
        }
    }

    /// Whether it is a software rasteriser.
    pub fn is_software(&self) -> bool {
        self.device_type == "Cpu"
    }
}

impl fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}, {}{}{})",
            self.name,
            self.backend,
            if self.is_software() {
                "software"
            } else {
                &self.device_type
            },
            if self.driver.is_empty() {
                String::new()
            } else {
                format!(", {}", self.driver)
            },
            match &self.raster_threads {
                Some(n) if n == "1" => ", 1 rasteriser thread".to_string(),
                Some(n) => format!(", {n} rasteriser threads"),
                None => String::new(),
            }
        )
    }
}

/// A device for headless rendering.
pub struct Gpu {
    /// The instance.
    pub instance: wgpu::Instance,
    /// The adapter.
    pub adapter: wgpu::Adapter,
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What was chosen.
    pub summary: AdapterSummary,
}

impl fmt::Debug for Gpu {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Gpu")
            .field("adapter", &self.summary)
            .finish()
    }
}

/// Requests a device from `adapter` with limits that fit it.
pub fn request_device(adapter: &wgpu::Adapter) -> Result<(wgpu::Device, wgpu::Queue), GpuError> {
    pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("rotorscope"),
        required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
        ..Default::default()
    }))
    .map_err(|source| GpuError::Device {
        adapter: AdapterSummary::new(&adapter.get_info()).to_string(),
        source,
    })
}

/// A wgpu instance over every backend (narrowed by `WGPU_BACKEND`), with or without the
/// display a window lives on; and the backends it tries, for messages.
pub fn instance(mut desc: wgpu::InstanceDescriptor) -> (wgpu::Instance, String) {
    desc.backends = wgpu::Backends::all();
    let desc = desc.with_env();
    let backends = format!("{:?}", desc.backends);
    (wgpu::Instance::new(desc), backends)
}

/// The best adapter of `instance` (a GPU before a software one), able to present to
/// `surface` when there is one: the one adapter choice of the export and the window.
pub fn request_adapter(
    instance: &wgpu::Instance,
    backends: &str,
    surface: Option<&wgpu::Surface<'_>>,
) -> Result<wgpu::Adapter, GpuError> {
    pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: surface,
        apply_limit_buckets: false,
    }))
    .map_err(|source| GpuError::NoAdapter {
        backends: backends.to_string(),
        source,
    })
}

impl Gpu {
    /// A device with no window: the best adapter (a GPU before a software one).
    pub fn headless() -> Result<Self, GpuError> {
        let (instance, backends) = instance(wgpu::InstanceDescriptor::new_without_display_handle());
        let adapter = request_adapter(&instance, &backends, None)?;
        let (device, queue) = request_device(&adapter)?;
        let summary = AdapterSummary::new(&adapter.get_info());
        Ok(Self {
            instance,
            adapter,
            device,
            queue,
            summary,
        })
    }
}

/// Describes an adapter (for callers that made their own, like the window).
pub fn summary(adapter: &wgpu::Adapter) -> AdapterSummary {
    AdapterSummary::new(&adapter.get_info())
}
