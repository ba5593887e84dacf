//! The `scanrig` binary: a thin front end over [`scanrig_cli::cli`].

fn main() -> std::process::ExitCode {
    scanrig_cli::cli::main()
}
