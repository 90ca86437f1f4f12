//! The `hevsim` command line. Kept thin: all logic lives in the library.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("inspect") if args.len() == 2 => match hevsim::Fmu::load(&args[1]) {
            Ok(fmu) => {
                print!("{}", fmu.description().summary());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("hevsim: {e}");
                ExitCode::FAILURE
            }
        },
        _ => {
            eprintln!("usage: hevsim inspect FILE.fmu");
            ExitCode::from(2)
        }
    }
}
