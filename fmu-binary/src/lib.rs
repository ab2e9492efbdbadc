//! The shared library of an FMU, checked before it is packed (`dhn fmu`,
//! the `fmu-pack` crate) or loaded (the importer of `cosim`).
//!
//! `dlopen` trusts the file it maps: a text file is refused with a terse
//! message, but a truncated library, whose segments reach past the end of
//! the file, is mapped anyway and the first read of a missing page kills
//! the process with SIGBUS. [`check`] reads the ELF header and the program
//! headers (only those bytes: object's `ReadCache`) and refuses, with a
//! message saying what is wrong, a file that is not an ELF shared object
//! of this platform's class, byte order and machine, or one with a segment
//! outside the file. [`exports`] reads the dynamic symbol table, for
//! [`missing_functions`] to list which of the FMI 2.0 functions
//! ([`FMI2_FUNCTIONS`]) a library does not define.
#![forbid(unsafe_code)]

use std::collections::BTreeSet;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

use object::elf::{self, FileHeader64};
use object::read::elf::{ElfFile64, FileHeader, ProgramHeader};
use object::{Endianness, Object, ObjectSymbol, ReadCache};

/// Every function of the FMI 2.0 C API (`fmi2Functions.h`): the common
/// ones, Co-Simulation's and Model Exchange's.
pub const FMI2_FUNCTIONS: [&str; 44] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
];

/// Where `e_ident` holds the class and the byte order (ELF's
/// `EI_CLASS`, `EI_DATA`).
const EI_CLASS: usize = 4;
const EI_DATA: usize = 5;

/// The ELF class of the libraries checked: 64-bit (`linux64`; the headers
/// are read as 64-bit ones).
const CLASS: u8 = elf::ELFCLASS64.0;

/// The ELF byte order of this platform.
const DATA: u8 = if cfg!(target_endian = "little") {
    elf::ELFDATA2LSB.0
} else {
    elf::ELFDATA2MSB.0
};

/// The ELF machine of this platform and its name, where known (`linux64`
/// is x86-64).
const MACHINE: Option<(u16, &str)> = if cfg!(target_arch = "x86_64") {
    Some((elf::EM_X86_64.0, "x86-64"))
} else if cfg!(target_arch = "aarch64") {
    Some((elf::EM_AARCH64.0, "AArch64"))
} else {
    None
};

/// Why a file is not a loadable shared library of this platform.
#[derive(Debug, thiserror::Error)]
pub enum BinaryError {
    /// The file cannot be read.
    #[error("cannot read it")]
    Io(#[from] io::Error),
    /// No ELF magic number.
    #[error("it is not a shared library: it starts with {start}, not with the ELF magic number 7f 45 4c 46")]
    NotElf {
        /// Its first bytes, in hexadecimal (`empty` for an empty file).
        start: String,
    },
    /// A 32-bit library where 64-bit is expected, or the reverse.
    #[error("it is a {found}-bit ELF file, expected {expected}-bit for this platform")]
    Class {
        /// 32 or 64 (or the raw class byte).
        found: u8,
        /// This platform's.
        expected: u8,
    },
    /// Big-endian where little-endian is expected, or the reverse.
    #[error("it is a {found} ELF file, expected {expected} for this platform")]
    ByteOrder {
        /// `big-endian`, `little-endian` or the raw byte.
        found: String,
        /// This platform's.
        expected: &'static str,
    },
    /// Built for another processor.
    #[error("it is built for ELF machine {found}, expected {expected} (this platform's)")]
    Machine {
        /// The machine's name, or its number.
        found: String,
        /// This platform's.
        expected: &'static str,
    },
    /// An executable, object file or core dump, not a shared object.
    #[error("it is an ELF file of type {found}, expected a shared object (ET_DYN)")]
    NotShared {
        /// The type's name, or its number.
        found: String,
    },
    /// The ELF headers are malformed or cut off.
    #[error("its ELF headers are malformed or cut off: {0}")]
    Malformed(String),
    /// Nothing to load.
    #[error("it has no loadable segment (PT_LOAD)")]
    NoSegments,
    /// A segment reaches past the end of the file.
    #[error(
        "its segment {index} ({kind}) ends at byte {end}, past the end of the file at {len} bytes: \
         the file is truncated (loading it would crash with SIGBUS)"
    )]
    Truncated {
        /// The program header's position (0-based).
        index: usize,
        /// Its type, e.g. `PT_LOAD`.
        kind: String,
        /// Where its bytes in the file end.
        end: u64,
        /// The file's length.
        len: u64,
    },
}

/// What [`check`] found: an ELF shared object of this platform whose
/// segments lie inside the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SharedObject {
    /// The file's length \[bytes\].
    pub len: u64,
    /// Its loadable segments.
    pub load_segments: usize,
}

/// Checks that `path` is an ELF shared object of this platform (class,
/// byte order, machine) whose every segment lies inside the file.
pub fn check(path: &Path) -> Result<SharedObject, BinaryError> {
    let mut file = File::open(path)?;
    let len = file.metadata()?.len();
    let mut ident = Vec::with_capacity(16);
    (&mut file).take(16).read_to_end(&mut ident)?;
    check_ident(&ident)?;

    let cache = ReadCache::new(file);
    let header = FileHeader64::<Endianness>::parse(&cache).map_err(malformed)?;
    let endian = header.endian().map_err(malformed)?;
    let machine = header.e_machine(endian);
    if let Some((expected, name)) = MACHINE {
        if machine.0 != expected {
            return Err(BinaryError::Machine {
                found: machine
                    .name()
                    .map_or_else(|| machine.0.to_string(), str::to_owned),
                expected: name,
            });
        }
    }
    let file_type = header.e_type(endian);
    if file_type != elf::ET_DYN {
        return Err(BinaryError::NotShared {
            found: file_type
                .name()
                .map_or_else(|| file_type.0.to_string(), str::to_owned),
        });
    }
    let segments = header.program_headers(endian, &cache).map_err(malformed)?;
    let mut load_segments = 0;
    for (index, segment) in segments.iter().enumerate() {
        let kind = segment.p_type(endian);
        if kind == elf::PT_LOAD {
            load_segments += 1;
        }
        let end = segment
            .p_offset(endian)
            .saturating_add(segment.p_filesz(endian));
        if end > len {
            return Err(BinaryError::Truncated {
                index,
                kind: kind
                    .name()
                    .map_or_else(|| kind.0.to_string(), str::to_owned),
                end,
                len,
            });
        }
    }
    if load_segments == 0 {
        return Err(BinaryError::NoSegments);
    }
    Ok(SharedObject { len, load_segments })
}

/// The names of the functions and objects `path`'s dynamic symbol table
/// defines with global binding (what `dlsym` finds).
pub fn exports(path: &Path) -> Result<BTreeSet<String>, BinaryError> {
    let cache = ReadCache::new(File::open(path)?);
    let elf = ElfFile64::<Endianness, _>::parse(&cache).map_err(malformed)?;
    Ok(elf
        .dynamic_symbols()
        .filter(|s| s.is_definition() && s.is_global())
        .filter_map(|s| s.name().ok().map(str::to_owned))
        .collect())
}

/// The functions of `wanted` that `exported` lacks, in `wanted`'s order.
pub fn missing_functions<'a>(exported: &BTreeSet<String>, wanted: &[&'a str]) -> Vec<&'a str> {
    wanted
        .iter()
        .copied()
        .filter(|name| !exported.contains(*name))
        .collect()
}

/// The magic number, class and byte order of `ident` (the file's first
/// bytes, up to 16).
fn check_ident(ident: &[u8]) -> Result<(), BinaryError> {
    if !ident.starts_with(&elf::ELFMAG) {
        let start = if ident.is_empty() {
            "nothing (the file is empty)".to_owned()
        } else {
            let hex: Vec<String> = ident.iter().take(4).map(|b| format!("{b:02x}")).collect();
            let text: String = ident
                .iter()
                .take(4)
                .map(|&b| {
                    if b.is_ascii_graphic() {
                        char::from(b)
                    } else {
                        '.'
                    }
                })
                .collect();
            format!("{} ({text:?})", hex.join(" "))
        };
        return Err(BinaryError::NotElf { start });
    }
    let class = ident.get(EI_CLASS).copied().unwrap_or(0);
    if class != CLASS {
        let bits = |c: u8| match c {
            1 => 32,
            2 => 64,
            other => other,
        };
        return Err(BinaryError::Class {
            found: bits(class),
            expected: bits(CLASS),
        });
    }
    let data = ident.get(EI_DATA).copied().unwrap_or(0);
    if data != DATA {
        let order = |d: u8| match d {
            1 => "little-endian".to_owned(),
            2 => "big-endian".to_owned(),
            other => format!("byte order {other}"),
        };
        return Err(BinaryError::ByteOrder {
            found: order(data),
            expected: if cfg!(target_endian = "little") {
                "little-endian"
            } else {
                "big-endian"
            },
        });
    }
    Ok(())
}

fn malformed(e: object::read::Error) -> BinaryError {
    BinaryError::Malformed(e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// This test executable: an ELF file of this platform (position
    /// independent, so of type ET_DYN like a shared object).
    fn this_executable() -> Vec<u8> {
        std::fs::read(std::env::current_exe().expect("the test's path")).expect("readable")
    }

    fn checked(bytes: &[u8]) -> Result<SharedObject, String> {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let path = dir.path().join("lib.so");
        std::fs::write(&path, bytes).expect("write");
        check(&path).map_err(|e| e.to_string())
    }

    #[test]
    fn an_elf_file_of_this_platform_passes() {
        let bytes = this_executable();
        let so = checked(&bytes).expect("the test executable is an ELF shared object");
        assert_eq!(so.len, bytes.len() as u64);
        assert!(so.load_segments >= 1);
    }

    #[test]
    fn a_truncated_file_names_the_segment_past_its_end() {
        let bytes = this_executable();
        // The headers stay whole, the first segment does not.
        let e = checked(&bytes[..4096]).expect_err("truncated");
        assert!(e.contains("past the end of the file at"), "{e}");
        assert!(e.contains("the file is truncated"), "{e}");
        let e = checked(&bytes[..40]).expect_err("cut inside the header");
        assert!(e.contains("malformed or cut off"), "{e}");
    }

    #[test]
    fn text_and_empty_files_are_not_elf() {
        let e = checked(b"not a library\n").expect_err("text");
        assert_eq!(
            e,
            "it is not a shared library: it starts with 6e 6f 74 20 (\"not.\"), \
             not with the ELF magic number 7f 45 4c 46"
        );
        let e = checked(b"").expect_err("empty");
        assert!(e.contains("nothing (the file is empty)"), "{e}");
    }

    #[test]
    fn another_class_machine_or_type_is_refused() {
        let good = this_executable();
        let mut bytes = good.clone();
        bytes[EI_CLASS] = 1;
        assert_eq!(
            checked(&bytes).expect_err("32-bit"),
            "it is a 32-bit ELF file, expected 64-bit for this platform"
        );
        let mut bytes = good.clone();
        bytes[EI_DATA] = 2;
        assert!(checked(&bytes)
            .expect_err("big-endian")
            .contains("big-endian ELF file"));
        if MACHINE.is_some() {
            // e_machine (offset 18, little-endian): ARM.
            let mut bytes = good.clone();
            bytes[18..20].copy_from_slice(&40u16.to_le_bytes());
            let e = checked(&bytes).expect_err("another machine");
            assert!(e.contains("built for ELF machine EM_ARM, expected"), "{e}");
        }
        // e_type (offset 16): a relocatable object.
        let mut bytes = good;
        bytes[16..18].copy_from_slice(&1u16.to_le_bytes());
        assert_eq!(
            checked(&bytes).expect_err("an object file"),
            "it is an ELF file of type ET_REL, expected a shared object (ET_DYN)"
        );
    }

    #[test]
    fn missing_functions_keep_the_wanted_order() {
        let exported: BTreeSet<String> = ["fmi2DoStep", "other"].map(str::to_owned).into();
        assert_eq!(
            missing_functions(&exported, &["fmi2GetVersion", "fmi2DoStep", "fmi2Reset"]),
            ["fmi2GetVersion", "fmi2Reset"]
        );
    }
}
