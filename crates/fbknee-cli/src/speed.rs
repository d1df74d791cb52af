//! Walking speeds on the command line: the clap parser of a speed flag over the core's
//! [`fbknee_core::speed::Speed`] (`2.2km/h`, `0.61m/s`), the one home of the units and of
//! the refusals. One parser for every subcommand that takes a speed (`evaluate`,
//! `optimize`); `sweep`'s `--speeds` uses the core's `parse_speeds`.

use clap::builder::TypedValueParser;
pub use fbknee_core::speed::Speed;

/// The clap parser of a speed flag: an error is a clap usage error (exit code 2) naming
/// the flag and the accepted forms.
pub fn speed_parser() -> impl TypedValueParser<Value = Speed> {
    clap::builder::StringValueParser::new().try_map(|s| s.parse::<Speed>())
}
