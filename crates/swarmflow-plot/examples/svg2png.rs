//! Renders an SVG file to PNG with the plots' embedded font:
//! `cargo run --release -p swarmflow-plot --example svg2png -- IN.svg OUT.png`.

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, input, output] = args.as_slice() else {
        eprintln!("usage: svg2png IN.svg OUT.png");
        std::process::exit(2);
    };
    let run = || -> Result<(), String> {
        let svg = std::fs::read_to_string(input).map_err(|e| format!("{input}: {e}"))?;
        let png = swarmflow_plot::png(&svg, 1.5).map_err(|e| e.to_string())?;
        std::fs::write(output, png).map_err(|e| format!("{output}: {e}"))
    };
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
