//! The page and its scripts, built into the binary: the one table of what
//! the live view serves.

/// The path of the event stream.
pub const EVENTS: &str = "/events";

/// A file the live view serves.
#[derive(Debug, Clone, Copy)]
pub struct Asset {
    /// Its path on the server.
    pub path: &'static str,
    /// Its `Content-Type`.
    pub content_type: &'static str,
    /// Its bytes.
    pub body: &'static [u8],
}

const HTML: &str = "text/html; charset=utf-8";
const JS: &str = "text/javascript; charset=utf-8";
const TEXT: &str = "text/plain; charset=utf-8";

/// Everything served besides [`EVENTS`]: the page, its script, and three.js
/// (vendored unmodified, `page/three/README.md`) with its licence.
pub const ASSETS: &[Asset] = &[
    Asset {
        path: "/",
        content_type: HTML,
        body: include_bytes!("page/index.html"),
    },
    Asset {
        path: "/viewer.js",
        content_type: JS,
        body: include_bytes!("page/viewer.js"),
    },
    Asset {
        path: "/three/three.module.js",
        content_type: JS,
        body: include_bytes!("page/three/three.module.js"),
    },
    Asset {
        path: "/three/three.core.js",
        content_type: JS,
        body: include_bytes!("page/three/three.core.js"),
    },
    Asset {
        path: "/three/OrbitControls.js",
        content_type: JS,
        body: include_bytes!("page/three/OrbitControls.js"),
    },
    Asset {
        path: "/three/lines/LineSegments2.js",
        content_type: JS,
        body: include_bytes!("page/three/lines/LineSegments2.js"),
    },
    Asset {
        path: "/three/lines/LineSegmentsGeometry.js",
        content_type: JS,
        body: include_bytes!("page/three/lines/LineSegmentsGeometry.js"),
    },
    Asset {
        path: "/three/lines/LineMaterial.js",
        content_type: JS,
        body: include_bytes!("page/three/lines/LineMaterial.js"),
    },
    Asset {
        path: "/three/LICENSE",
        content_type: TEXT,
        body: include_bytes!("page/three/LICENSE"),
    },
];

/// The asset at `path` (`/index.html` is `/`).
pub fn asset(path: &str) -> Option<&'static Asset> {
    let path = if path == "/index.html" { "/" } else { path };
    ASSETS.iter().find(|a| a.path == path)
}
