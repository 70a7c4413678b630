//! With the `backend` feature, finds PETSc (and its MPI) by pkg-config and checks that
//! its build is the one the hand-written declarations of `src/backend/ffi.rs` assume:
//! real double-precision scalars, 32-bit indices, Open MPI. Fails with what to install
//! or change otherwise. Without the feature there is nothing to link.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");
    #[cfg(feature = "backend")]
    backend::probe();
}

#[cfg(feature = "backend")]
mod backend {
    const INSTALL: &str = "install PETSc with its development files (Debian/Ubuntu: \
        `apt-get install petsc-dev`), or point PKG_CONFIG_PATH at the folder holding PETSc's petsc.pc";

    fn fail(message: String) -> ! {
        eprintln!("\nerror: tetfem-petsc: {message}\n");
        std::process::exit(1);
    }

    pub fn probe() {
        let petsc = pkg_config::Config::new()
            .atleast_version("3.15")
            .probe("petsc")
            .or_else(|_| pkg_config::Config::new().atleast_version("3.15").probe("PETSc"))
            .unwrap_or_else(|e| fail(format!("PETSc 3.15 or newer was not found by pkg-config ({e}); {INSTALL}")));
        let conf =
            petsc.include_paths.iter().map(|p| p.join("petscconf.h")).find(|p| p.exists()).unwrap_or_else(|| {
                fail(format!("petscconf.h is not in PETSc's include paths {:?}", petsc.include_paths))
            });
        let text = std::fs::read_to_string(&conf).unwrap_or_else(|e| fail(format!("{}: {e}", conf.display())));
        let defined = |name: &str| text.lines().any(|l| l.split_whitespace().take(2).eq(["#define", name]));
        if defined("PETSC_USE_64BIT_INDICES") {
            fail(format!(
                "{} uses 64-bit indices; tetfem's declarations are for PETSc's default 32-bit PetscInt",
                conf.display()
            ));
        }
        if !defined("PETSC_USE_REAL_DOUBLE") || defined("PETSC_USE_COMPLEX") {
            fail(format!("{} is not a real double-precision build; tetfem needs PetscScalar = double", conf.display()));
        }
        if !defined("PETSC_HAVE_OMPI_MAJOR_VERSION") {
            fail(format!(
                "{} was not built with Open MPI; tetfem's MPI declarations are for Open MPI's ABI",
                conf.display()
            ));
        }
        // The MPI functions tetfem calls itself (rank, size, all-gather) come from MPI's
        // own library, which PETSc's link line does not name.
        if let Err(e) = pkg_config::Config::new().probe("ompi-c") {
            fail(format!("Open MPI's ompi-c was not found by pkg-config ({e}); {INSTALL}"));
        }
    }
}
