//! Roads (ISO 8608 spectrum, determinism, profile names, CSV) and the Wk filter.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use plant_emulator::road::csv::CsvRoad;
use plant_emulator::road::iso8608::{class_psd, Iso8608Road, DX};
use plant_emulator::road::{Drive, Road, RoadError, RoadSpec};
use plant_emulator::wk::WkFilter;
use rustfft::{num_complex::Complex, FftPlanner};

/// One-sided Welch PSD (Hann window, 50 % overlap) of samples `dx` apart: (n, G(n)).
fn welch(samples: &[f64], dx: f64, segment: usize) -> Vec<(f64, f64)> {
    let window: Vec<f64> = (0..segment)
        .map(|i| 0.5 * (1.0 - (2.0 * std::f64::consts::PI * i as f64 / segment as f64).cos()))
        .collect();
    let power: f64 = window.iter().map(|w| w * w).sum();
    let fft = FftPlanner::new().plan_fft_forward(segment);
    let mut psd = vec![0.0; segment / 2];
    let mut count = 0;
    let mut start = 0;
    while start + segment <= samples.len() {
        let mut buf: Vec<Complex<f64>> = (0..segment)
            .map(|i| Complex::new(samples[start + i] * window[i], 0.0))
            .collect();
        fft.process(&mut buf);
        for (k, p) in psd.iter_mut().enumerate() {
            *p += 2.0 * buf[k].norm_sqr() * dx / power;
        }
        count += 1;
        start += segment / 2;
    }
    let dn = 1.0 / (segment as f64 * dx);
    psd.iter()
        .enumerate()
        .map(|(k, p)| (k as f64 * dn, p / count as f64))
        .collect()
}

#[test]
fn iso8608_class_c_spectrum_lies_within_25_percent_of_the_class_line() {
    let drive = Drive {
        speed: 20.0,
        duration: 60.0,
        seed: 1,
    };
    let road = Iso8608Road::new('C', drive, 2.6).unwrap();
    // Resample every 5 cm (Nyquist 10 cycles/m), then average Welch bins over third-octave
    // bands from 0.05 to 2 cycles/m.
    let step = (0.05 / DX).round() as usize;
    let samples: Vec<f64> = road
        .left_track()
        .samples()
        .iter()
        .step_by(step)
        .copied()
        .collect();
    let psd = welch(&samples, DX * step as f64, 4096);
    let mut centre: f64 = 0.05;
    let mut worst: f64 = 0.0;
    while centre <= 2.1 {
        let (lo, hi) = (centre / 2f64.powf(1.0 / 6.0), centre * 2f64.powf(1.0 / 6.0));
        let bins: Vec<f64> = psd
            .iter()
            .filter(|(n, _)| *n >= lo && *n < hi)
            .map(|(n, g)| g / class_psd('C', *n).unwrap())
            .collect();
        assert!(!bins.is_empty(), "no Welch bin in the band at {centre}");
        let ratio = bins.iter().sum::<f64>() / bins.len() as f64;
        eprintln!(
            "{centre:>6.3} cycles/m: estimate / class line = {ratio:.3} ({} bins)",
            bins.len()
        );
        worst = worst.max((ratio - 1.0).abs());
        centre *= 2f64.powf(1.0 / 3.0);
    }
    assert!(
        worst <= 0.25,
        "worst band off the class line by {:.0} %",
        100.0 * worst
    );
}

#[test]
fn the_same_seed_gives_the_same_road_and_another_seed_another() {
    let build = |seed| {
        let spec: RoadSpec = "iso8608:C".parse().unwrap();
        spec.build(
            Drive {
                speed: 20.0,
                duration: 30.0,
                seed,
            },
            2.6,
        )
        .unwrap()
    };
    let (a, b, c) = (build(1), build(1), build(2));
    let times: Vec<f64> = (0..3000).map(|k| k as f64 * 0.01).collect();
    let heights = |r: &dyn Road| times.iter().map(|t| r.heights(*t)).collect::<Vec<_>>();
    assert_eq!(heights(a.as_ref()), heights(b.as_ref()));
    assert_ne!(heights(a.as_ref()), heights(c.as_ref()));
    // Left and right are independent tracks; the rear follows the front.
    let h = heights(a.as_ref());
    assert!(h.iter().any(|w| (w[0] - w[1]).abs() > 1e-3));
    let delay = 2.6 / 20.0;
    let later = a.heights(10.0 + delay);
    assert!((later[2] - a.heights(10.0)[0]).abs() < 1e-12);
}

#[test]
fn paper_bumps_peak_at_their_amplitude_and_the_rear_follows() {
    let road = "paper-bumps"
        .parse::<RoadSpec>()
        .unwrap()
        .build(
            Drive {
                speed: 20.0,
                duration: 24.0,
                seed: 1,
            },
            2.6,
        )
        .unwrap();
    let samples: Vec<[f64; 4]> = (0..24_000)
        .map(|k| road.heights(k as f64 * 0.001))
        .collect();
    let peak = |i: usize, from: f64, to: f64| {
        samples[(from * 1000.0) as usize..(to * 1000.0) as usize]
            .iter()
            .map(|h| h[i])
            .fold(0.0, f64::max)
    };
    assert!((peak(0, 1.0, 2.0) - 0.10).abs() < 1e-6);
    assert!((peak(0, 15.0, 16.0) - 0.15).abs() < 1e-6);
    assert!(
        peak(1, 1.0, 2.0) == 0.0,
        "the right track is flat while the left bumps"
    );
    assert!((peak(1, 20.0, 21.0) - 0.15).abs() < 1e-6);
    let max = samples
        .iter()
        .flat_map(|h| h.iter())
        .fold(0.0f64, |m, v| m.max(*v));
    assert!(
        (max - 0.15).abs() < 1e-6,
        "the road's largest displacement is 0.15 m"
    );
    assert!((road.heights(1.3 + 0.13)[2] - road.heights(1.3)[0]).abs() < 1e-12);
}

#[test]
fn profile_names_parse_or_say_what_is_wrong() {
    assert_eq!("paper-bumps".parse::<RoadSpec>(), Ok(RoadSpec::PaperBumps));
    assert_eq!("iso8608:c".parse::<RoadSpec>(), Ok(RoadSpec::Iso8608('C')));
    assert_eq!(
        "step:0.15".parse::<RoadSpec>(),
        Ok(RoadSpec::Step {
            height: 0.15,
            at: 0.5
        })
    );
    for bad in [
        "paper",
        "iso8608:Z",
        "iso8608:CC",
        "sine:x:0.1",
        "sine:-1:0.1",
        "sweep:1:2",
        "step:0.1:-3",
        "",
    ] {
        let e = bad.parse::<RoadSpec>().unwrap_err().to_string();
        assert!(e.contains(&format!("{bad:?}")), "{bad}: {e}");
    }
    let spec = RoadSpec::PaperBumps;
    assert!(matches!(
        spec.build(
            Drive {
                speed: 0.0,
                duration: 1.0,
                seed: 1
            },
            2.6
        ),
        Err(RoadError::BadDrive(_))
    ));
}

#[test]
fn csv_roads_interpolate_and_report_bad_lines() {
    let road = CsvRoad::parse("t,left,right\n0,0,0\n1,0.1,0.2\n2,0.1,0.2\n", 0.5).unwrap();
    let h = road.heights(0.5);
    assert!((h[0] - 0.05).abs() < 1e-12 && (h[1] - 0.1).abs() < 1e-12);
    assert!((h[2] - 0.0).abs() < 1e-12, "the rear is 0.5 s behind");
    assert_eq!(road.heights(5.0)[3], 0.2, "the last row is held");
    for (text, needle) in [
        ("", "empty file"),
        ("t,a,b\n0,0,0\n", "line 1"),
        ("t,fl,fr,rl,rr\n0,0,0,0\n", "line 2: 4 fields"),
        (
            "t,left,right\n0,0,0\n0,1,1\n",
            "line 3: time 0 does not increase",
        ),
        ("t,left,right\n0,x,0\n", "line 2: \"x\" is not a number"),
        ("t,left,right\n", "no data rows"),
    ] {
        let e = CsvRoad::parse(text, 0.1).unwrap_err();
        assert!(e.contains(needle), "{text:?}: {e}");
    }
}

#[test]
fn wk_matches_the_iso_2631_check_values_within_3_percent() {
    let wk = WkFilter::new(1000.0);
    for (f, want) in [
        (1.0, 0.482),
        (2.0, 0.531),
        (4.0, 0.967),
        (8.0, 1.036),
        (16.0, 0.769),
        (31.5, 0.405),
    ] {
        let got = wk.magnitude(f);
        eprintln!("|Wk({f} Hz)| = {got:.4} (check value {want})");
        assert!((got - want).abs() / want < 0.03, "{f} Hz: {got} vs {want}");
    }
}

#[test]
fn wk_filtering_a_sine_scales_it_by_the_magnitude() {
    let mut wk = WkFilter::new(1000.0);
    let f = 4.0;
    let mut peak: f64 = 0.0;
    for k in 0..20_000 {
        let y = wk.process((2.0 * std::f64::consts::PI * f * k as f64 / 1000.0).sin());
        if k > 10_000 {
            peak = peak.max(y.abs());
        }
    }
    assert!(
        (peak - wk.magnitude(f)).abs() < 0.01,
        "{peak} vs {}",
        wk.magnitude(f)
    );
}
