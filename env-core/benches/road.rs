//! ISO 8608 road generation: `Iso8608::build` (both sides, class D, default
//! bands) at dx = 0.02 m over 0.2, 1, 4 and 16 km of rough section. The
//! FFT synthesis is O(L log L): the time per metre should grow only slowly
//! with the length (less evenly where M has a large prime factor).

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use env_core::road::Iso8608;

fn build(c: &mut Criterion) {
    let mut group = c.benchmark_group("iso8608_build");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    for km in [0.2, 1.0, 4.0, 16.0] {
        let spec = Iso8608 {
            length: km * 1000.0,
            ..Iso8608::default()
        };
        group.throughput(Throughput::Elements((spec.length / spec.dx) as u64));
        group.bench_with_input(
            BenchmarkId::from_parameter(format!("{km}km")),
            &spec,
            |b, spec| b.iter(|| black_box(spec.build(black_box(1)).expect("road"))),
        );
    }
    group.finish();
}

criterion_group!(benches, build);
criterion_main!(benches);
