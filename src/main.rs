//! The `handfit` binary: parses the command line and hands over to [`handfit::cli`].

fn main() -> std::process::ExitCode {
    handfit::cli::main()
}
