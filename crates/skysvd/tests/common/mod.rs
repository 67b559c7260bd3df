//! What the solver's integration tests share.

use skysvd::atmosphere::AtmosphereConfig;
use skysvd::progress::Silent;
use skysvd::sky::SkyEngine;
use std::sync::OnceLock;

/// Earth with 6 wavelengths and a coarser solver: the same code paths, a fraction of the time.
pub fn engine() -> &'static SkyEngine {
    static ENGINE: OnceLock<SkyEngine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        let mut c = AtmosphereConfig::preset("earth").unwrap();
        c.sampling.wavelengths_nm = vec![400.0, 450.0, 500.0, 550.0, 600.0, 680.0];
        c.sampling.source_sun_cosines = 16;
        c.sampling.source_view_cosines = 16;
        SkyEngine::new(c, &Silent).unwrap()
    })
}
