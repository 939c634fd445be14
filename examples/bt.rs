use kdray::build::{BuildConfig, Builder};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let threads: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let k: u32 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(2);
    let bunny = kdray::scene::obj::load_mesh("../shared/data/stanford-bunny.obj").unwrap();
    let mesh = if k > 0 {
        kdray::generate::subdivide_midpoint(&bunny, k)
    } else {
        bunny
    };
    let mut c = BuildConfig::default();
    c.threads = threads;
    let b = Builder::new(c);
    let mut tree = b.build(&mesh).unwrap();
    let mut v = Vec::new();
    for _ in 0..reps {
        let t = std::time::Instant::now();
        b.rebuild(&mesh, &mut tree).unwrap();
        v.push(t.elapsed().as_secs_f64() * 1e3);
    }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!("median {:.2} ms", v[v.len() / 2]);
}
