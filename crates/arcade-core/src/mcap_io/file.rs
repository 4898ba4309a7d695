//! File plumbing shared by the dataset and bag readers and writers: mapping an
//! MCAP file read-only with early, clear errors, turning `mcap` errors into
//! one-line reasons, and writing through a temporary file that is renamed into
//! place only once complete.

use std::fs::{self, File, OpenOptions};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use memmap2::Mmap;

use crate::error::{Error, Result};

/// An MCAP file mapped read-only, with its summary section (when it has one).
pub(crate) struct MappedMcap {
    pub(crate) map: Mmap,
    pub(crate) summary: Option<mcap::Summary>,
}

pub(crate) fn dataset_error(reason: impl Into<String>, path: &Path) -> Error {
    Error::Dataset {
        reason: reason.into(),
        path: path.to_path_buf(),
    }
}

/// One line describing an `mcap` error, in this crate's words.
pub(crate) fn mcap_reason(e: &mcap::McapError) -> String {
    use mcap::McapError as M;
    let one_line = |s: String| s.split_whitespace().collect::<Vec<_>>().join(" ");
    match e {
        M::BadMagic => "not an MCAP file (bad magic bytes)".to_owned(),
        M::UnexpectedEof | M::BadFooter => {
            "truncated MCAP file (it ends in the middle of a record; `mcap recover` may repair it)"
                .to_owned()
        }
        M::UnexpectedEoc => "corrupt MCAP file (a chunk ends in the middle of a record)".to_owned(),
        M::BadChunkCrc { .. } | M::BadDataCrc { .. } | M::BadSummaryCrc { .. } => {
            format!("corrupt MCAP file ({})", one_line(e.to_string()))
        }
        M::Parse(inner) => format!(
            "corrupt MCAP file (record parse failed: {})",
            one_line(inner.to_string())
        ),
        M::Io(inner) => format!(
            "I/O error while reading the MCAP file ({})",
            one_line(inner.to_string())
        ),
        other => format!("corrupt MCAP file ({})", one_line(other.to_string())),
    }
}

/// Opens and maps `path`, checks both magics, and reads the summary.
///
/// A file that starts without the MCAP magic is "not an MCAP file"; one that
/// starts with it but does not end with it is "truncated".
pub(crate) fn map_mcap(path: &Path) -> Result<MappedMcap> {
    let file = File::open(path).map_err(|source| Error::Io {
        action: "open",
        path: path.to_path_buf(),
        source,
    })?;
    let len = file
        .metadata()
        .map_err(|source| Error::Io {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?
        .len();
    let magic = mcap::MAGIC;
    if len < magic.len() as u64 {
        return Err(dataset_error(
            format!("not an MCAP file (only {len} bytes)"),
            path,
        ));
    }
    // SAFETY: the map is read-only and private to this process. If another
    // process truncates or rewrites the file while it is mapped, reads may see
    // changed bytes or fault (SIGBUS); that is the documented caveat of every
    // memory-mapped reader, and ARCADE never modifies a file it is reading
    // (its writers replace files by renaming a new one into place).
    let map = unsafe { Mmap::map(&file) }.map_err(|source| Error::Io {
        action: "map",
        path: path.to_path_buf(),
        source,
    })?;
    if !map.starts_with(magic) {
        return Err(dataset_error("not an MCAP file (bad magic bytes)", path));
    }
    if map.len() < 2 * magic.len() || !map.ends_with(magic) {
        return Err(dataset_error(
            "truncated or unfinished MCAP file (no end magic; `mcap recover` may repair it)",
            path,
        ));
    }
    let summary = mcap::Summary::read(&map).map_err(|e| dataset_error(mcap_reason(&e), path))?;
    Ok(MappedMcap { map, summary })
}

/// Without a summary, the record length limit (records inside a chunk may be
/// larger than the compressed file).
const UNINDEXED_RECORD_LIMIT: usize = 1 << 30;

impl MappedMcap {
    /// Options for streaming messages out of the file: chunk and data CRCs
    /// checked, and no record longer than the file or than its largest chunk
    /// uncompressed (so a garbage length cannot make the reader buffer much).
    pub(crate) fn stream_options(&self) -> mcap::sans_io::LinearReaderOptions {
        let largest_chunk = match &self.summary {
            Some(s) => s
                .chunk_indexes
                .iter()
                .map(|c| usize::try_from(c.uncompressed_size).unwrap_or(usize::MAX))
                .max()
                .unwrap_or(0),
            None => UNINDEXED_RECORD_LIMIT,
        };
        mcap::sans_io::LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_record_length_limit(self.map.len().max(largest_chunk))
    }
}

/// A file written under a temporary name in the destination's directory and
/// renamed into place by [`AtomicOutput::commit`]; dropped uncommitted, the
/// temporary file is removed, so a failed or abandoned write leaves nothing.
pub(crate) struct AtomicOutput {
    final_path: PathBuf,
    tmp_path: PathBuf,
    committed: bool,
}

impl AtomicOutput {
    /// Creates `.<name>.tmp-<pid>` beside `path`.
    pub(crate) fn create(path: &Path) -> Result<(Self, BufWriter<File>)> {
        let name = path.file_name().ok_or_else(|| Error::InvalidArgument {
            what: "output path".into(),
            reason: format!("'{}' does not name a file", path.display()),
        })?;
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".tmp-{}", std::process::id()));
        let tmp_path = path.with_file_name(tmp_name);
        let file = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp_path)
            .map_err(|source| Error::Io {
                action: "create",
                path: tmp_path.clone(),
                source,
            })?;
        let out = Self {
            final_path: path.to_path_buf(),
            tmp_path,
            committed: false,
        };
        Ok((out, BufWriter::with_capacity(1 << 20, file)))
    }

    /// The destination.
    pub(crate) fn final_path(&self) -> &Path {
        &self.final_path
    }

    /// Flushes and fsyncs `writer`, then renames the temporary file to the
    /// destination (replacing it) and fsyncs the directory.
    pub(crate) fn commit(mut self, writer: BufWriter<File>) -> Result<()> {
        let io_err = |action: &'static str, path: &Path| {
            let path = path.to_path_buf();
            move |source| Error::Io {
                action,
                path,
                source,
            }
        };
        let file = writer
            .into_inner()
            .map_err(|e| e.into_error())
            .map_err(io_err("write", &self.tmp_path))?;
        file.sync_all().map_err(io_err("sync", &self.tmp_path))?;
        drop(file);
        fs::rename(&self.tmp_path, &self.final_path)
            .map_err(io_err("rename into", &self.final_path))?;
        self.committed = true;
        // Make the rename durable; not every file system lets a directory be
        // synced, and the data is already safe, so a failure here is not fatal.
        let dir = match self.final_path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if let Err(e) = File::open(&dir).and_then(|d| d.sync_all()) {
            tracing::debug!("cannot sync directory {}: {e}", dir.display());
        }
        Ok(())
    }
}

impl Drop for AtomicOutput {
    fn drop(&mut self) {
        if !self.committed
            && let Err(e) = fs::remove_file(&self.tmp_path)
            && e.kind() != std::io::ErrorKind::NotFound
        {
            tracing::warn!(
                "cannot remove temporary file {}: {e}",
                self.tmp_path.display()
            );
        }
    }
}

/// Starts an MCAP writer with the ROS 2 profile on an [`AtomicOutput`] for `path`.
pub(crate) fn create_ros2_writer(
    path: &Path,
) -> Result<(AtomicOutput, mcap::Writer<BufWriter<File>>)> {
    let (output, file) = AtomicOutput::create(path)?;
    let library = format!(
        "arcade-core {}; {}",
        env!("CARGO_PKG_VERSION"),
        mcap::LIBRARY_IDENTIFIER
    );
    let writer = mcap::WriteOptions::new()
        .profile(super::PROFILE)
        .library(library)
        .create(file)
        .map_err(|e| super::writer::write_error(e, path))?;
    Ok((output, writer))
}
