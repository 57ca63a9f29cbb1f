//! Maps, map files and scenarios.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use robocover_core::episode::scenario;
use robocover_core::grid::mapio::{self, ImageParams};
use robocover_core::sensing::scan;
use robocover_core::Error;
use robocover_core::Map;

use crate::errors::{to_py, OrRaise};

/// An occupancy grid: `grid` (uint8, rows x cols, row 0 = lowest y; 0
/// free, 1 occupied, 255 unknown), `resolution` (m per cell) and `origin`
/// (x, y, yaw of the lower-left corner).
#[pyclass(frozen, name = "Map", module = "robocover._core")]
pub struct PyMap {
    pub inner: Map,
}

#[pymethods]
impl PyMap {
    #[new]
    #[pyo3(signature = (grid, resolution=0.5, origin=None))]
    // Spelled out because pyo3 shows only literal defaults, and the stub
    // check compares them.
    #[pyo3(text_signature = "(grid, resolution=0.5, origin=(0.0, 0.0, 0.0))")]
    fn new(
        py: Python<'_>,
        grid: &Bound<'_, PyAny>,
        resolution: f64,
        origin: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let origin: [f64; 3] = match origin {
            None => [0.0; 3],
            // An array extracts only a sequence of its length, checked first.
            Some(o) => o
                .extract::<[f64; 3]>()
                .map_err(|_| {
                    let got = o.repr().map_or_else(|_| "?".into(), |r| r.to_string());
                    Error::Map(format!(
                        "origin must be three numbers (x, y, yaw), got {got}"
                    ))
                })
                .or_raise(py)?,
        };
        // Anything but a uint8 grid goes through the Python checks, which
        // name what is wrong with it (dtype, NaN, shape, values).
        let grid: PyReadonlyArray2<'_, u8> = match grid.extract() {
            Ok(a) => a,
            Err(_) => py
                .import("robocover.maps")?
                .call_method1("grid_from_array", (grid,))?
                .extract()?,
        };
        let view = grid.as_array();
        let (rows, cols) = view.dim();
        // Refused before the cells are copied.
        Map::check_size(rows, cols).or_raise(py)?;
        let cells: Vec<u8> = view.iter().copied().collect();
        let inner = Map::new(rows, cols, cells, resolution, origin).or_raise(py)?;
        Ok(PyMap { inner })
    }

    /// The cells as a new uint8 array (rows x cols, row 0 = lowest y).
    #[getter]
    fn grid<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let m = &self.inner;
        let arr = numpy::PyArray1::from_slice(py, m.grid()).reshape([m.rows(), m.cols()])?;
        Ok(arr)
    }

    #[getter]
    fn resolution(&self) -> f64 {
        self.inner.resolution()
    }

    #[getter]
    fn origin(&self) -> (f64, f64, f64) {
        let o = self.inner.origin();
        (o[0], o[1], o[2])
    }

    /// (rows, cols).
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.inner.rows(), self.inner.cols())
    }

    /// Extent along x, metres.
    #[getter]
    fn width(&self) -> f64 {
        self.inner.width()
    }

    /// Extent along y, metres.
    #[getter]
    fn height(&self) -> f64 {
        self.inner.height()
    }

    /// A copy at a coarser resolution (a whole multiple of this one):
    /// occupied where any cell is, unknown where most cells are.
    fn coarsen(&self, py: Python<'_>, resolution: f64) -> PyResult<PyMap> {
        Ok(PyMap {
            inner: self.inner.coarsen(resolution).or_raise(py)?,
        })
    }

    /// LiDAR ranges in metres (float32, poses x beams) from each pose (its
    /// first three columns: x, y, theta) along each beam angle relative to
    /// its heading; inf where nothing blocks within `range_max`.
    fn scan<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        angles: PyReadonlyArray1<'py, f64>,
        range_max: f64,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let bad = |m: String| Err(to_py(py, Error::Config(m)));
        let (poses, angles) = (poses.as_array(), angles.as_array());
        if poses.ncols() < 3 {
            return bad(format!(
                "poses must have x, y and theta columns, got shape {:?}",
                poses.shape()
            ));
        }
        if !(poses.iter().all(|v| v.is_finite()) && angles.iter().all(|v| v.is_finite())) {
            return bad("poses and angles must be finite".into());
        }
        if !(range_max.is_finite() && range_max > 0.0) {
            return bad(format!(
                "range_max must be a finite number > 0 m, got {range_max}"
            ));
        }
        let poses: Vec<[f64; 3]> = poses
            .rows()
            .into_iter()
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        let angles: Vec<f64> = angles.to_vec();
        let ranges = scan::ranges(&self.inner, &poses, &angles, range_max);
        PyArray1::from_vec(py, ranges).reshape([poses.len(), angles.len()])
    }

    fn __repr__(&self) -> String {
        let m = &self.inner;
        format!(
            "Map({} x {} cells, {} m/cell, {} m x {} m, origin {:?})",
            m.rows(),
            m.cols(),
            m.resolution(),
            m.width(),
            m.height(),
            m.origin()
        )
    }

    /// Pickles as its grid, resolution and origin.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        (Bound<'py, PyArray2<u8>>, f64, (f64, f64, f64)),
    )> {
        let this = slf.get();
        Ok((
            slf.get_type().into_any(),
            (this.grid(slf.py())?, this.resolution(), this.origin()),
        ))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyMap>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }
}

/// Loads a PGM or PNG occupancy image with map_server's trinary rule.
#[pyfunction]
// Every argument is required: `robocover.load_map` holds the defaults.
#[pyo3(signature = (path, *, resolution, origin, negate, occupied_thresh, free_thresh))]
pub fn load_image(
    py: Python<'_>,
    path: PathBuf,
    resolution: f64,
    origin: (f64, f64, f64),
    negate: bool,
    occupied_thresh: f64,
    free_thresh: f64,
) -> PyResult<PyMap> {
    let params = ImageParams {
        resolution,
        origin: [origin.0, origin.1, origin.2],
        negate,
        occupied_thresh,
        free_thresh,
    };
    let inner = py
        .detach(|| mapio::load_image(&path, &params))
        .or_raise(py)?;
    Ok(PyMap { inner })
}

/// Loads a ROS map_server YAML file and its image.
#[pyfunction]
pub fn load_ros_yaml(py: Python<'_>, path: PathBuf) -> PyResult<PyMap> {
    let inner = py.detach(|| mapio::load_ros_yaml(&path)).or_raise(py)?;
    Ok(PyMap { inner })
}

#[pyfunction]
pub fn scenario_names() -> Vec<&'static str> {
    scenario::names()
}

/// A scenario's description, team size, episode length and start zone.
#[pyfunction]
pub fn scenario_info<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    let s = scenario::get(name).or_raise(py)?;
    let d = PyDict::new(py);
    d.set_item("name", s.name)?;
    d.set_item("description", s.description)?;
    d.set_item("default_robots", s.default_robots)?;
    let z = s.start_zone;
    d.set_item("start_zone", (z.x0, z.y0, z.x1, z.y1))?;
    d.set_item("procedural", s.procedural)?;
    Ok(d)
}
