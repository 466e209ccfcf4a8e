//! Arrays in and out. Every array argument is an [`Arr`] (any array-like, float32 on the
//! way in), read by [`view`]: its size counted against the call's [`Budget`] before
//! anything is converted or copied, every value checked against the core's bound
//! ([`check_bounds`]). Results go out as numpy arrays of the core's buffers ([`array`]).

use std::borrow::Cow;

use numpy::ndarray::IxDyn;
use numpy::{
    AllowTypeChange, IntoPyArray, PyArrayDyn, PyArrayLike, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

#[cfg(doc)]
use rlsysid_core::envs::MAX_ABS_VALUE;

use crate::bounds::{check_bounds, Budget};

/// Positions and velocities returned together.
pub(crate) type Pair<'py> = (Bound<'py, PyArrayDyn<f32>>, Bound<'py, PyArrayDyn<f32>>);

/// An array argument read by [`view`]: its shape and its data in row-major order.
pub(crate) type View<'a> = (Vec<usize>, Cow<'a, [f32]>);

/// An array argument: any array-like of numbers, converted to float32 (numpy's rules) on
/// the way in. An ndarray of another dtype is converted by numpy into a new array of its
/// size, which is refused first when that alone is beyond `MAX_CALL_BYTES`
/// (`np.broadcast_to` makes a float64 view of 10⁹ rows in a few bytes; converted, it is
/// 12 GB). [`view`] counts the conversion in its call's budget.
pub(crate) struct Arr<'py> {
    a: PyArrayLike<'py, f32, IxDyn, AllowTypeChange>,
    /// Whether the argument was converted into a new array (anything but a float32 ndarray).
    converted: bool,
}

impl<'a, 'py> FromPyObject<'a, 'py> for Arr<'py> {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let converted = ob.cast::<PyArrayDyn<f32>>().is_err();
        if let Ok(u) = ob.cast::<PyUntypedArray>() {
            if converted {
                Budget::new().take("an array converted to float32", u.shape(), 4)?;
            }
        }
        Ok(Arr {
            a: PyArrayLike::extract(ob)?,
            converted,
        })
    }
}

/// An array's shape and its data in row-major order, every value checked
/// ([`check_bounds`]: every array argument is a state or an action). A copy is made only
/// when the array is not C-contiguous, and is counted against `budget` first: a zero-stride
/// view (`np.broadcast_to`) of 10⁹ rows is a few bytes until it is copied.
pub(crate) fn view<'a>(arg: &'a Arr<'_>, name: &str, budget: &mut Budget) -> PyResult<View<'a>> {
    let a = &arg.a;
    let shape = a.shape().to_vec();
    if arg.converted {
        budget.take(name, &shape, 4)?;
    }
    let data = match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => {
            budget.take(name, &shape, 4)?;
            Cow::Owned(a.as_array().iter().copied().collect())
        }
    };
    check_bounds(name, &shape, &data)?;
    Ok((shape, data))
}

/// [`view`] of each (argument, name), in order; the first refusal is the call's.
pub(crate) fn views<'a, const N: usize>(
    args: [(&'a Arr<'_>, &str); N],
    budget: &mut Budget,
) -> PyResult<[View<'a>; N]> {
    let read = args
        .into_iter()
        .map(|(a, name)| view(a, name, budget))
        .collect::<PyResult<Vec<_>>>()?;
    Ok(read
        .try_into()
        .unwrap_or_else(|_| unreachable!("one view per argument")))
}

/// `data` as an owned vector; a borrowed one is copied, within `budget`.
pub(crate) fn owned(data: Cow<'_, [f32]>, name: &str, budget: &mut Budget) -> PyResult<Vec<f32>> {
    if let Cow::Borrowed(s) = &data {
        budget.take(name, &[s.len()], 4)?;
    }
    Ok(data.into_owned())
}

/// `v` as a numpy array of `shape` (without a copy).
pub(crate) fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    v.into_pyarray(py).reshape(shape.to_vec())
}

/// Checks `values` as every state and action argument is checked where it is read (finite,
/// within ±[`MAX_ABS_VALUE`]; a `FormatError` names `name` and the index), for Python code
/// that reads states itself (`rlsysid.gym`'s start states).
#[pyfunction]
pub(crate) fn check_values(name: &str, values: Arr<'_>) -> PyResult<()> {
    view(&values, name, &mut Budget::new()).map(|_| ())
}
