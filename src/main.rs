use std::process::ExitCode;

fn main() -> ExitCode {
    besd::cli::main()
}
