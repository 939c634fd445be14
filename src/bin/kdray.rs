//! The kdray command line.

fn main() {
    eprintln!("kdray: the command line is not built yet");
    std::process::exit(2);
}
