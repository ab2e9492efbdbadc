//! FMU states: get, set, free, serialize, deserialize.
#![allow(non_snake_case)]

use super::{component, out, run, slice, slice_mut};
use crate::error::{Error, Status};
use crate::ffi::{fmi2Byte, fmi2Component, fmi2FMUstate, fmi2Status};
use crate::instance::Snapshot;

/// Marks a live FMU state.
const STATE_MAGIC: u64 = 0x5a7e_d0c5_fa11_0b0e;

/// What an `fmi2FMUstate` points to.
#[derive(Debug)]
struct StateBox {
    magic: u64,
    snapshot: Snapshot,
}

/// The snapshot behind an FMU state pointer.
///
/// # Safety
/// `state` is NULL or a pointer returned by this library as an FMU state
/// and not yet freed.
unsafe fn snapshot_of<'a>(state: fmi2FMUstate) -> Result<&'a mut StateBox, Error> {
    // SAFETY: per this function's contract.
    let boxed = unsafe { state.cast::<StateBox>().as_mut() }
        .ok_or_else(|| Error::new("FMUstate is NULL"))?;
    if boxed.magic == STATE_MAGIC {
        Ok(boxed)
    } else {
        Err(Error::new("FMUstate is not an FMU state of this FMU"))
    }
}

/// Stores `snapshot` in `*slot`: overwrites the state already there, or
/// allocates a new one.
///
/// # Safety
/// `*slot` is NULL or an FMU state of this library.
unsafe fn store(slot: &mut fmi2FMUstate, snapshot: Snapshot) -> Result<(), Error> {
    if slot.is_null() {
        let boxed = Box::new(StateBox {
            magic: STATE_MAGIC,
            snapshot,
        });
        *slot = Box::into_raw(boxed).cast();
    } else {
        // SAFETY: a non-NULL `*slot` is one of our states (contract).
        unsafe { snapshot_of(*slot) }?.snapshot = snapshot;
    }
    Ok(())
}

/// `fmi2GetFMUstate`: saves the instance into `*FMUstate` (a new state if
/// it is NULL, else the one it points to is overwritten).
///
/// # Safety
/// `c` from fmi2Instantiate; `FMUstate` points to NULL or to a state of
/// this FMU.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2GetFMUstate", |comp| {
        // SAFETY: `FMUstate` is a writable pointer (contract), NULL checked.
        let slot = unsafe { out(FMUstate, "FMUstate") }?;
        let snapshot = comp.instance.snapshot()?;
        // SAFETY: `*slot` is NULL or one of our states (contract).
        unsafe { store(slot, snapshot) }?;
        comp.logger.log(
            Status::Ok,
            &format!("fmi2GetFMUstate: saved at t = {} s", comp.instance.time_s()),
        );
        Ok(())
    })
}

/// `fmi2SetFMUstate`: restores a saved state.
///
/// # Safety
/// `c` from fmi2Instantiate; `FMUstate` a live state of this FMU.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2SetFMUstate", |comp| {
        // SAFETY: `FMUstate` is NULL or one of our states (contract).
        let saved = unsafe { snapshot_of(FMUstate) }?;
        comp.instance.restore(&saved.snapshot)
    })
}

/// `fmi2FreeFMUstate`: frees `*FMUstate` and sets it to NULL (a NULL state
/// is nothing to free).
///
/// # Safety
/// `c` from fmi2Instantiate; `FMUstate` points to NULL or a live state of
/// this FMU.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2FreeFMUstate", |_| {
        // SAFETY: `FMUstate` is a writable pointer (contract), NULL checked.
        let slot = unsafe { out(FMUstate, "FMUstate") }?;
        if slot.is_null() {
            return Ok(());
        }
        // SAFETY: `*slot` is one of our states (contract), checked by magic.
        unsafe { snapshot_of(*slot) }?;
        // SAFETY: it came from `Box::into_raw` in `store` and is freed
        // once: the slot is nulled right after.
        drop(unsafe { Box::from_raw(slot.cast::<StateBox>()) });
        *slot = std::ptr::null_mut();
        Ok(())
    })
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// `c` from fmi2Instantiate; `FMUstate` a live state; `size` writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2SerializedFMUstateSize", |comp| {
        // SAFETY: pointers per this function's contract, NULL checked.
        let (saved, size) = unsafe { (snapshot_of(FMUstate)?, out(size, "size")?) };
        *size = comp.instance.serialize(&saved.snapshot).len();
        Ok(())
    })
}

/// `fmi2SerializeFMUstate`: writes the state into `serializedState`, whose
/// `size` must be at least fmi2SerializedFMUstateSize.
///
/// # Safety
/// `c` from fmi2Instantiate; `FMUstate` a live state; `serializedState`
/// holds `size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2SerializeFMUstate", |comp| {
        // SAFETY: pointers per this function's contract, NULL checked.
        let (saved, buffer) = unsafe {
            (
                snapshot_of(FMUstate)?,
                slice_mut(serializedState.cast::<u8>(), size, "serializedState")?,
            )
        };
        let bytes = comp.instance.serialize(&saved.snapshot);
        let target = buffer.get_mut(..bytes.len()).ok_or_else(|| {
            Error::new(format!(
                "size = {size} bytes, but the serialized state needs {} (see fmi2SerializedFMUstateSize)",
                bytes.len()
            ))
        })?;
        target.copy_from_slice(&bytes);
        Ok(())
    })
}

/// `fmi2DeSerializeFMUstate`: reads a serialized state into `*FMUstate`
/// (a new state if it is NULL, else the one it points to is overwritten).
///
/// # Safety
/// `c` from fmi2Instantiate; `serializedState` holds `size` bytes;
/// `FMUstate` points to NULL or a live state.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: `c` per this function's contract.
    let comp = unsafe { component(c) };
    run(comp, "fmi2DeSerializeFMUstate", |comp| {
        // SAFETY: pointers per this function's contract, NULL checked.
        let (bytes, slot) = unsafe {
            (
                slice(serializedState.cast::<u8>(), size, "serializedState")?,
                out(FMUstate, "FMUstate")?,
            )
        };
        let snapshot = comp.instance.deserialize(bytes)?;
        // SAFETY: `*slot` is NULL or one of our states (contract).
        unsafe { store(slot, snapshot) }
    })
}
