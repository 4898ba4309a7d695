//! Resolution of mesh URIs: `package://NAME/rest`, `file://` and plain paths.
//!
//! A `package://NAME/...` URI is looked up, in this order, in
//! 1. packages named explicitly ([`PackageResolver::with_package`]),
//! 2. search directories given explicitly ([`PackageResolver::with_search_dir`]),
//! 3. the directories of the `ROS_PACKAGE_PATH` environment variable (`:`-separated),
//!    unless [`PackageResolver::ignore_env`] was called.
//!
//! A search directory `D` provides package `NAME` when `D` itself is named `NAME`,
//! or `D/NAME` is a directory, or `D/*/NAME` is a directory (one level of
//! nesting, as in a colcon workspace's `src/`).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Finds the files behind mesh URIs.
#[derive(Clone, Debug, Default)]
pub struct PackageResolver {
    packages: Vec<(String, PathBuf)>,
    search_dirs: Vec<PathBuf>,
    ignore_env: bool,
}

impl PackageResolver {
    /// A resolver that uses `ROS_PACKAGE_PATH` only.
    pub fn new() -> Self {
        Self::default()
    }

    /// Maps package `name` to directory `dir`.
    pub fn with_package(mut self, name: impl Into<String>, dir: impl Into<PathBuf>) -> Self {
        self.packages.push((name.into(), dir.into()));
        self
    }

    /// Adds a directory to search for packages.
    pub fn with_search_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.search_dirs.push(dir.into());
        self
    }

    /// Adds one command-line style entry: `NAME=DIR` maps package `NAME` to
    /// `DIR` ([`with_package`](Self::with_package)); anything else is a
    /// directory to search ([`with_search_dir`](Self::with_search_dir)).
    /// This is the grammar of `arcade-cli`'s `--package-dir` and of the Python
    /// review's `package_dirs`.
    pub fn with_entry(self, entry: &str) -> Self {
        match entry.split_once('=') {
            Some((name, dir)) => self.with_package(name, dir),
            None => self.with_search_dir(entry),
        }
    }

    /// Does not read `ROS_PACKAGE_PATH`.
    pub fn ignore_env(mut self) -> Self {
        self.ignore_env = true;
        self
    }

    fn all_search_dirs(&self) -> Vec<PathBuf> {
        let mut dirs = self.search_dirs.clone();
        if !self.ignore_env
            && let Some(env) = std::env::var_os("ROS_PACKAGE_PATH")
        {
            dirs.extend(std::env::split_paths(&env).filter(|p| !p.as_os_str().is_empty()));
        }
        dirs
    }

    /// The directory of package `name`.
    pub fn find_package(&self, name: &str) -> Option<PathBuf> {
        if let Some((_, dir)) = self.packages.iter().find(|(n, _)| n == name) {
            return Some(dir.clone());
        }
        for dir in self.all_search_dirs() {
            if dir.file_name().is_some_and(|f| f == name) && dir.is_dir() {
                return Some(dir);
            }
            let direct = dir.join(name);
            if direct.is_dir() {
                return Some(direct);
            }
            if let Ok(entries) = std::fs::read_dir(&dir) {
                for e in entries.flatten() {
                    let nested = e.path().join(name);
                    if nested.is_dir() {
                        return Some(nested);
                    }
                }
            }
        }
        None
    }

    /// Resolves a URI to an existing file. Relative paths are taken relative to `base_dir`.
    pub fn resolve(&self, uri: &str, base_dir: Option<&Path>) -> Result<PathBuf> {
        let not_found = |package: &str| Error::PackageNotFound {
            uri: uri.to_owned(),
            package: package.to_owned(),
            searched: {
                let mut s: Vec<String> = self
                    .packages
                    .iter()
                    .map(|(n, d)| format!("{n}={}", d.display()))
                    .collect();
                s.extend(
                    self.all_search_dirs()
                        .iter()
                        .map(|d| d.display().to_string()),
                );
                if s.is_empty() {
                    "nothing: set ROS_PACKAGE_PATH or pass a package directory".to_owned()
                } else {
                    s.join(", ")
                }
            },
        };
        let path = if let Some(rest) = uri.strip_prefix("package://") {
            let (package, rel) = rest.split_once('/').unwrap_or((rest, ""));
            let dir = self
                .find_package(package)
                .ok_or_else(|| not_found(package))?;
            dir.join(rel)
        } else if let Some(rest) = uri.strip_prefix("file://") {
            PathBuf::from(rest)
        } else {
            let p = PathBuf::from(uri);
            match base_dir {
                Some(b) if p.is_relative() => b.join(p),
                _ => p,
            }
        };
        if path.is_file() {
            Ok(path)
        } else {
            Err(Error::Io {
                action: "find mesh",
                path,
                source: std::io::Error::from(std::io::ErrorKind::NotFound),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolves_package_uris_through_each_route() {
        let tmp = std::env::temp_dir().join(format!("arcade-pkg-test-{}", std::process::id()));
        let pkg = tmp.join("ws").join("src").join("my_robot").join("meshes");
        std::fs::create_dir_all(&pkg).ok();
        std::fs::write(pkg.join("a.stl"), b"solid").ok();
        let uri = "package://my_robot/meshes/a.stl";
        let expected = pkg.join("a.stl");

        let explicit = PackageResolver::new()
            .ignore_env()
            .with_package("my_robot", tmp.join("ws/src/my_robot"));
        assert_eq!(explicit.resolve(uri, None).ok(), Some(expected.clone()));

        let search = PackageResolver::new()
            .ignore_env()
            .with_search_dir(tmp.join("ws/src"));
        assert_eq!(search.resolve(uri, None).ok(), Some(expected.clone()));

        let nested = PackageResolver::new()
            .ignore_env()
            .with_search_dir(tmp.join("ws"));
        assert_eq!(nested.resolve(uri, None).ok(), Some(expected.clone()));

        // Command-line entries: NAME=DIR names a package, a plain DIR is searched.
        let named = format!("my_robot={}", tmp.join("ws/src/my_robot").display());
        for entry in [named, tmp.join("ws").display().to_string()] {
            let r = PackageResolver::new().ignore_env().with_entry(&entry);
            assert_eq!(r.resolve(uri, None).ok(), Some(expected.clone()), "{entry}");
        }
        let wrong = format!("other={}", tmp.join("ws/src/my_robot").display());
        let r = PackageResolver::new().ignore_env().with_entry(&wrong);
        assert!(r.resolve(uri, None).is_err());
        // The load options of a list of entries: every entry counts.
        let ws = tmp.join("ws").display().to_string();
        let entries = crate::robot::LoadOptions::from_package_entries([wrong.as_str(), &ws]);
        let r = entries.packages.ignore_env();
        assert_eq!(r.resolve(uri, None).ok(), Some(expected.clone()));
        let entries = crate::robot::LoadOptions::from_package_entries(vec![wrong.clone()]);
        assert!(entries.packages.ignore_env().resolve(uri, None).is_err());

        let none = PackageResolver::new().ignore_env();
        let err = none
            .resolve(uri, None)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("package 'my_robot' not found"), "{err}");

        let rel = PackageResolver::new().ignore_env();
        assert_eq!(
            rel.resolve("meshes/a.stl", Some(&tmp.join("ws/src/my_robot")))
                .ok(),
            Some(expected)
        );
        std::fs::remove_dir_all(&tmp).ok();
    }
}
