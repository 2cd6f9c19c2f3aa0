//! The names an ELF shared library exports, read from its dynamic symbol table without
//! loading it: `cosim validate` checks a binary for another machine, or one whose
//! initialisers must not run, as well as one that would load here.

/// The defined global or weak symbols of default or protected visibility in `.dynsym`,
/// or why the file cannot be read as an ELF shared library.
pub fn exported_symbols(bytes: &[u8]) -> Result<Vec<String>, String> {
    if bytes.get(..4) != Some(b"\x7fELF".as_slice()) {
        return Err("not an ELF file".to_owned());
    }
    let wide = match bytes.get(4) {
        Some(1) => false,
        Some(2) => true,
        _ => return Err("an ELF file of unknown class".to_owned()),
    };
    let little = match bytes.get(5) {
        Some(1) => true,
        Some(2) => false,
        _ => return Err("an ELF file of unknown byte order".to_owned()),
    };
    let r = Reader { bytes, little };
    let truncated = || "a truncated ELF file".to_owned();
    let (shoff, shentsize, shnum) = if wide {
        (r.u64(0x28), r.u16(0x3A), r.u16(0x3C))
    } else {
        (r.u32(0x20).map(u64::from), r.u16(0x2E), r.u16(0x30))
    };
    let (shoff, shentsize, shnum) = (
        shoff.ok_or_else(truncated)?,
        u64::from(shentsize.ok_or_else(truncated)?),
        shnum.ok_or_else(truncated)?,
    );
    let section = |i: u64| -> Option<Section> {
        let at = usize::try_from(shoff.checked_add(i.checked_mul(shentsize)?)?).ok()?;
        Some(if wide {
            Section {
                kind: r.u32(at + 4)?,
                offset: r.u64(at + 24)?,
                size: r.u64(at + 32)?,
                link: r.u32(at + 40)?,
                entsize: r.u64(at + 56)?,
            }
        } else {
            Section {
                kind: r.u32(at + 4)?,
                offset: u64::from(r.u32(at + 16)?),
                size: u64::from(r.u32(at + 20)?),
                link: r.u32(at + 24)?,
                entsize: u64::from(r.u32(at + 36)?),
            }
        })
    };
    const SHT_DYNSYM: u32 = 11;
    let dynsym = (0..u64::from(shnum))
        .filter_map(section)
        .find(|s| s.kind == SHT_DYNSYM)
        .ok_or_else(|| "no dynamic symbol table (.dynsym)".to_owned())?;
    let strings = section(u64::from(dynsym.link)).ok_or_else(truncated)?;
    let entsize = if dynsym.entsize > 0 {
        dynsym.entsize
    } else if wide {
        24
    } else {
        16
    };
    let mut names = Vec::new();
    for i in 0..dynsym.size / entsize {
        let at = dynsym
            .offset
            .checked_add(i * entsize)
            .and_then(|a| usize::try_from(a).ok())
            .ok_or_else(truncated)?;
        let (name, info, other, shndx) = if wide {
            (r.u32(at), r.u8(at + 4), r.u8(at + 5), r.u16(at + 6))
        } else {
            (r.u32(at), r.u8(at + 12), r.u8(at + 13), r.u16(at + 14))
        };
        let (Some(name), Some(info), Some(other), Some(shndx)) = (name, info, other, shndx) else {
            return Err(truncated());
        };
        let binding = info >> 4;
        let visibility = other & 3;
        // Undefined (imported) symbols have section index 0; local, hidden and internal
        // ones cannot be looked up by a host.
        if shndx == 0 || !matches!(binding, 1 | 2) || !matches!(visibility, 0 | 3) {
            continue;
        }
        let start = strings
            .offset
            .checked_add(u64::from(name))
            .filter(|_| u64::from(name) < strings.size)
            .and_then(|a| usize::try_from(a).ok())
            .ok_or_else(truncated)?;
        let tail = bytes.get(start..).ok_or_else(truncated)?;
        let end = tail.iter().position(|&b| b == 0).ok_or_else(truncated)?;
        names.push(String::from_utf8_lossy(&tail[..end]).into_owned());
    }
    Ok(names)
}

struct Section {
    kind: u32,
    offset: u64,
    size: u64,
    link: u32,
    entsize: u64,
}

struct Reader<'a> {
    bytes: &'a [u8],
    little: bool,
}

impl Reader<'_> {
    fn take<const N: usize>(&self, at: usize) -> Option<[u8; N]> {
        self.bytes.get(at..at.checked_add(N)?)?.try_into().ok()
    }
    fn u8(&self, at: usize) -> Option<u8> {
        self.bytes.get(at).copied()
    }
    fn u16(&self, at: usize) -> Option<u16> {
        let b = self.take::<2>(at)?;
        Some(if self.little {
            u16::from_le_bytes(b)
        } else {
            u16::from_be_bytes(b)
        })
    }
    fn u32(&self, at: usize) -> Option<u32> {
        let b = self.take::<4>(at)?;
        Some(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }
    fn u64(&self, at: usize) -> Option<u64> {
        let b = self.take::<8>(at)?;
        Some(if self.little {
            u64::from_le_bytes(b)
        } else {
            u64::from_be_bytes(b)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_master_itself_exports_what_nm_would_list() {
        // The test binary is an executable, not a library, but its own dynamic table holds
        // at least the libc functions it imports, which must not be listed as exported.
        let Ok(exe) = std::env::current_exe() else {
            return;
        };
        let Ok(bytes) = std::fs::read(exe) else {
            return;
        };
        let names = exported_symbols(&bytes);
        assert!(names.is_ok(), "{names:?}");
        let names = names.unwrap_or_default();
        assert!(
            !names.iter().any(|n| n == "malloc"),
            "imports are no exports"
        );
    }

    #[test]
    fn what_is_not_elf_is_said_so() {
        assert_eq!(
            exported_symbols(b"MZ\x90\x00"),
            Err("not an ELF file".to_owned())
        );
        assert_eq!(
            exported_symbols(b"\x7fELF\x02\x01"),
            Err("a truncated ELF file".to_owned())
        );
    }
}
