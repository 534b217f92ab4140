fn main() {
    for f in ["../shared/data/balljoint.tdf", "../shared/data/tooth.tdf"] {
        let t = std::time::Instant::now();
        let d = porospline::io::tdf_file::TdfFile::read(std::path::Path::new(f)).unwrap();
        println!("{f}: read {:?} m={} n={} periods {:?} tdf dims {:?} tbss dims {:?}", t.elapsed(), d.tpms_code, d.structure_code, d.periods, d.tdf.dims(), d.tbss.volume().dims());
        let j = d.tbss.jacobian_report(101);
        println!("{:?}", j);
        println!("{:?}", d.tbss.volume_report());
        let c = d.tdf.control();
        println!("tdf range {} {}", c.iter().cloned().fold(f64::INFINITY, f64::min), c.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
        println!("bbox {:?}", d.tbss.bounding_box());
    }
}
