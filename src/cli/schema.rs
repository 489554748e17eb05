//! `pixytrack schema`: every scenario key with its default and allowed values, and the
//! hidden `pixytrack parse-args -- ARGS...`, which says whether a command line parses.

use std::process::ExitCode;

use clap::{Args, Parser};

/// Arguments of `schema`.
#[derive(Debug, Args)]
pub struct SchemaArgs {
    /// One JSON object per key (`path`, `default` where the schema has one, `allowed`,
    /// `kinds`) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Prints one line per key: `path  default  allowed values`.
pub fn execute(a: &SchemaArgs) -> anyhow::Result<ExitCode> {
    for k in pixytrack::config::schema::keys() {
        if a.json {
            // No `default` for a key of an array entry (`null` is an optional key's default).
            let mut obj = serde_json::json!({
                "path": k.path,
                "allowed": k.allowed,
                "kinds": k.kinds,
            });
            if let Some(d) = &k.default {
                obj["default"] = d.clone();
            }
            println!("{obj}");
            continue;
        }
        let default = match &k.default {
            None => "-".to_string(),
            Some(v) => v.to_string(),
        };
        let mut line = format!("{:<40} {default}", k.path);
        if !k.allowed.is_empty() {
            line.push_str(&format!("  ({})", k.allowed.join(" | ")));
        }
        if !k.kinds.is_empty() {
            line.push_str(&format!("  [kind: {}]", k.kinds.join(", ")));
        }
        println!("{}", line.trim_end());
    }
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `parse-args`.
#[derive(Debug, Args)]
pub struct ParseArgs {
    /// The command line after `pixytrack`.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub args: Vec<String>,
}

/// Exit 0 if `pixytrack ARGS...` parses (a `--help` or `--version` request counts), else
/// clap's message on stderr and exit 2, as the real command would.
pub fn parse_args(a: &ParseArgs) -> ExitCode {
    let argv = std::iter::once("pixytrack".to_string()).chain(a.args.iter().cloned());
    match super::Cli::try_parse_from(argv) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e)
            if matches!(
                e.kind(),
                clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion
            ) =>
        {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{}", e.render());
            ExitCode::from(2)
        }
    }
}
