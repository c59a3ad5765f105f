//! Scenario decode throughput (TFRecord framing + CRC + prost + typed view), one core: the real
//! WOMD samples (where present) and a synthetic shard.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use recoat::womd::{Scenario, TfRecordReader, TfRecordWriter};
use std::hint::black_box;
use std::path::Path;

/// Decodes every record through one payload buffer, kept across iterations as a
/// `ScenarioReader` keeps it across the records of a shard.
fn decode_all(bytes: &[u8], payload: &mut Vec<u8>) -> usize {
    let mut reader = TfRecordReader::new(bytes);
    let mut tracks = 0;
    while reader.read_into(payload).unwrap() {
        tracks += Scenario::decode(payload).unwrap().tracks.len();
    }
    tracks
}

fn bench_file(c: &mut Criterion, name: &str, bytes: Vec<u8>) {
    let scenarios = TfRecordReader::new(&bytes[..]).count() as u64;
    let mut group = c.benchmark_group("decode");
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    group.bench_function(format!("{name} MB/s ({scenarios} scenarios)"), |b| {
        let mut payload = Vec::new();
        b.iter(|| black_box(decode_all(&bytes, &mut payload)))
    });
    group.throughput(Throughput::Elements(scenarios));
    group.bench_function(format!("{name} scenarios/s"), |b| {
        let mut payload = Vec::new();
        b.iter(|| black_box(decode_all(&bytes, &mut payload)))
    });
    group.finish();
}

fn decode(c: &mut Criterion) {
    let real = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/womd");
    for name in [
        "motion_data_one_scenario.tfrecord",
        "womd_scenario_input.tfrecord",
        "gpudrive_womd_5scenarios_lossy.tfrecord",
    ] {
        match std::fs::read(real.join(name)) {
            Ok(bytes) => bench_file(c, name, bytes),
            Err(_) => eprintln!("skipped {name}: absent"),
        }
    }
    let mut writer = TfRecordWriter::new(Vec::new());
    for i in 0..32 {
        writer
            .write_record(&recoat::synth::generate_scenario(1, i).encode())
            .unwrap();
    }
    bench_file(c, "synthetic", writer.into_inner());
}

criterion_group! {
    name = benches;
    config = recoat_benches::criterion();
    targets = decode
}
criterion_main!(benches);
