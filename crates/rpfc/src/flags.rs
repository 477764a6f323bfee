//! The library names the fields of its settings (`samples`, `max_evaluations`, `alpha`:
//! the Python package's argument names); this front end names its flags. Before an error
//! is printed, every field the library names that is a flag of the CLI becomes that flag
//! (`samples` -> `--samples`, `max_evaluations` -> `--max-evaluations`); any other field
//! (a scenario key such as `pfc.rise_time`, a run index) is kept.

use std::collections::BTreeSet;
use std::sync::OnceLock;

use clap::CommandFactory;
use rpfc_sim::batch::BatchError;
use rpfc_sim::jobs::margins::MarginsError;
use rpfc_sim::jobs::replot::ReplotError;
use rpfc_sim::jobs::reproduce::ReportError;
use rpfc_sim::text::BadValue;

/// Every long flag of every command (`samples`, `max-evaluations`, ...).
fn long_flags() -> &'static BTreeSet<String> {
    static FLAGS: OnceLock<BTreeSet<String>> = OnceLock::new();
    FLAGS.get_or_init(|| {
        let mut out = BTreeSet::new();
        let mut todo = vec![crate::args::Cli::command()];
        while let Some(cmd) = todo.pop() {
            out.extend(cmd.get_arguments().filter_map(|a| a.get_long().map(str::to_string)));
            todo.extend(cmd.get_subcommands().cloned());
        }
        out
    })
}

/// The CLI's flag for the library's `field`, if it has one.
pub(crate) fn flag_of(field: &str) -> Option<String> {
    let long = field.replace('_', "-");
    long_flags().contains(&long).then(|| format!("--{long}"))
}

/// Rename the fields of the library's errors in `e` (and the errors it wraps) to flags.
pub(crate) fn name_flags(e: &mut anyhow::Error) {
    if let Some(b) = e.downcast_mut::<BatchError>() {
        b.rename_field(&flag_of);
    }
    if let Some(r) = e.downcast_mut::<ReportError>() {
        r.rename_field(&flag_of);
    }
    if let Some(v) = e.downcast_mut::<BadValue>() {
        v.rename_field(&flag_of);
    }
    if let Some(ReplotError::Window(v)) = e.downcast_mut::<ReplotError>() {
        v.rename_field(&flag_of);
    }
    if let Some(MarginsError::Invalid(v)) = e.downcast_mut::<MarginsError>() {
        v.rename_field(&flag_of);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_become_flags_and_other_fields_stay() {
        assert_eq!(flag_of("samples").as_deref(), Some("--samples"));
        assert_eq!(flag_of("max_evaluations").as_deref(), Some("--max-evaluations"));
        assert_eq!(flag_of("require_gm").as_deref(), Some("--require-gm"));
        assert_eq!(flag_of("pfc.rise_time"), None);
        assert_eq!(flag_of("grid points"), None);
        let mut e =
            anyhow::Error::from(rpfc_sim::jobs::worst_case::parse_alpha("9:1").unwrap_err()).context("worst-case");
        name_flags(&mut e);
        assert!(format!("{e:#}").starts_with("worst-case: --alpha = 9:1: expected"), "{e:#}");
    }
}
