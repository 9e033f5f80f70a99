fn main() {
    let path = std::env::args().nth(1).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    for _ in 0..3 {
        let t = std::time::Instant::now();
        let soup = tg_core::mesh::Format::Off.parse(&bytes).unwrap();
        let t1 = t.elapsed();
        let mesh = tg_core::Mesh::from_soup("x", &soup, tg_core::mesh::Scale::Factor(1.0)).unwrap();
        let t2 = t.elapsed();
        let m = tg_core::mass::mass_properties(&mesh, 1000.0).unwrap();
        let t3 = t.elapsed();
        println!(
            "parse {:?} repair {:?} mass {:?} ({})",
            t1,
            t2 - t1,
            t3 - t2,
            m.volume_m3
        );
    }
}
