//! The `fov` command (its code is the library's [`fov_sim::cli`]).

fn main() -> std::process::ExitCode {
    let status = fov_sim::cli::run(std::env::args_os());
    std::process::ExitCode::from(u8::try_from(status).unwrap_or(u8::MAX))
}
