//! The `skelstream` command line. See `skelstream --help` and README.md.

fn main() {
    std::process::exit(skelstream::cli::main());
}
