//! The Debian packages `cargo xtask test` needs, installed with apt-get when missing: directly as root, through
//! `sudo` otherwise. Where neither works (not root and no sudo, or no apt-get) it stops before any work and names
//! the packages, so a fresh machine never fails half-way for want of one of them.

use std::process::Command;

/// One system package and how to tell that it is installed.
pub struct Package {
    /// The Debian package name.
    pub name: &'static str,
    /// What the tests use it for, for the messages.
    pub used_for: &'static str,
    pub installed: fn() -> bool,
}

/// The packages of the test command: valgrind for the memcheck run of the conformance suites, mingw-w64 to link the
/// win64 binaries, Wine to run the Windows test binaries.
pub fn test_packages() -> [Package; 3] {
    [
        Package {
            name: "valgrind",
            used_for: "the memcheck run of the conformance suites",
            installed: || super::platform::on_path("valgrind"),
        },
        Package {
            name: "gcc-mingw-w64-x86-64",
            used_for: "linking the win64 FMU binaries",
            installed: || super::platform::on_path(super::platform::MINGW_GCC),
        },
        Package {
            name: "wine64",
            used_for: "running the Windows test binaries",
            installed: super::platform::wine_installed,
        },
    ]
}

/// How apt-get can be run on this machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Privilege {
    /// We are root: apt-get directly.
    Root,
    /// Not root, sudo is installed: `sudo apt-get`.
    Sudo,
}

/// Root runs apt-get itself; anyone else needs sudo; without it nothing can be installed.
pub fn privilege(is_root: bool, has_sudo: bool) -> Option<Privilege> {
    match (is_root, has_sudo) {
        (true, _) => Some(Privilege::Root),
        (false, true) => Some(Privilege::Sudo),
        (false, false) => None,
    }
}

/// The two commands that install `packages` (program first): `apt-get update`, then `apt-get install`.
/// `DEBIAN_FRONTEND` is passed as an argument of sudo, which does not pass the caller's environment on.
pub fn install_commands(privilege: Privilege, packages: &[&str]) -> [Vec<String>; 2] {
    let prefix: Vec<String> = match privilege {
        Privilege::Root => vec!["env".into()],
        Privilege::Sudo => vec!["sudo".into()],
    };
    let with = |args: &[&str]| -> Vec<String> {
        prefix
            .iter()
            .cloned()
            .chain(std::iter::once(
                "DEBIAN_FRONTEND=noninteractive".to_string(),
            ))
            .chain(args.iter().map(|a| a.to_string()))
            .collect()
    };
    let mut install = with(&["apt-get", "install", "-y", "-qq"]);
    install.extend(packages.iter().map(|p| p.to_string()));
    [with(&["apt-get", "update", "-qq"]), install]
}

/// The error when the packages cannot be installed from here: which ones, what for, and how.
pub fn cannot_install(missing: &[&Package], reason: &str) -> String {
    let names: Vec<&str> = missing.iter().map(|p| p.name).collect();
    let what: Vec<String> = missing
        .iter()
        .map(|p| format!("{} ({})", p.name, p.used_for))
        .collect();
    format!(
        "cargo xtask test needs the system packages {}; {reason}. Install them as root \
         (`apt-get install {}` on Debian/Ubuntu), then run it again",
        what.join(", "),
        names.join(" ")
    )
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .ok()
        .filter(|o| o.status.success())
        .is_some_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// Installs the missing `packages`, or fails naming them.
pub fn ensure(packages: &[Package]) -> Result<(), String> {
    let missing: Vec<&Package> = packages.iter().filter(|p| !(p.installed)()).collect();
    if missing.is_empty() {
        return Ok(());
    }
    if !super::platform::on_path("apt-get") {
        return Err(cannot_install(&missing, "apt-get is not available"));
    }
    let Some(how) = privilege(is_root(), super::platform::on_path("sudo")) else {
        return Err(cannot_install(
            &missing,
            "this user is not root and sudo is not installed",
        ));
    };
    let names: Vec<&str> = missing.iter().map(|p| p.name).collect();
    eprintln!(
        "xtask test: installing {} with apt-get{}",
        names.join(" "),
        if how == Privilege::Sudo {
            " through sudo"
        } else {
            ""
        }
    );
    for cmd in install_commands(how, &names) {
        super::run(Command::new(&cmd[0]).args(&cmd[1..]))
            .map_err(|e| cannot_install(&missing, &format!("installing them failed: {e}")))?;
    }
    let still: Vec<&Package> = missing.into_iter().filter(|p| !(p.installed)()).collect();
    if still.is_empty() {
        Ok(())
    } else {
        Err(cannot_install(
            &still,
            "apt-get ran but they are still not found",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn root_runs_apt_get_itself_and_anyone_else_through_sudo() {
        assert_eq!(privilege(true, false), Some(Privilege::Root));
        assert_eq!(privilege(true, true), Some(Privilege::Root));
        assert_eq!(privilege(false, true), Some(Privilege::Sudo));
        assert_eq!(privilege(false, false), None);
        let [update, install] = install_commands(Privilege::Root, &["valgrind", "wine64"]);
        assert_eq!(
            update,
            [
                "env",
                "DEBIAN_FRONTEND=noninteractive",
                "apt-get",
                "update",
                "-qq"
            ]
        );
        assert_eq!(
            install,
            [
                "env",
                "DEBIAN_FRONTEND=noninteractive",
                "apt-get",
                "install",
                "-y",
                "-qq",
                "valgrind",
                "wine64"
            ]
        );
        assert!(!install.iter().any(|a| a == "sudo"));
        let [update, install] = install_commands(Privilege::Sudo, &["valgrind"]);
        assert_eq!(update[0], "sudo");
        assert_eq!(install[0], "sudo");
        assert_eq!(install.last().unwrap(), "valgrind");
    }

    #[test]
    fn every_test_package_is_installed_when_missing_and_named_when_it_cannot_be() {
        let packages = test_packages();
        let names: Vec<&str> = packages.iter().map(|p| p.name).collect();
        assert_eq!(names, ["valgrind", "gcc-mingw-w64-x86-64", "wine64"]);
        let missing: Vec<&Package> = packages.iter().collect();
        let e = cannot_install(&missing, "this user is not root and sudo is not installed");
        for n in names {
            assert!(e.contains(n), "{n} not named: {e}");
        }
        assert!(e.contains("not root"), "{e}");
        assert!(
            e.contains("apt-get install valgrind gcc-mingw-w64-x86-64 wine64"),
            "{e}"
        );
    }
}
