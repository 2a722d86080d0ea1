//! Development tool: compares variants of the spectral LLD definitions with an openSMILE CSV.
//! usage: spectral_explore IN.wav REF.egemaps.csv [frame_seconds] [preemph]
use ggflow_audio::{decode_file_mono, WavReader};
use ggflow_features::dsp::loudness::Loudness;
use ggflow_features::dsp::mel::{FreqScale, TriangularFilterbank};
use ggflow_features::dsp::mfcc::Mfcc;
use ggflow_features::dsp::spectral::*;
use ggflow_features::dsp::spectrum::{next_pow2, Spectrum};
use ggflow_features::dsp::window::{window_f32, WindowKind};
use std::collections::BTreeMap;

fn sma3(x: &[f32]) -> Vec<f32> {
    (0..x.len())
        .map(|i| {
            let lo = i.saturating_sub(1);
            let hi = (i + 1).min(x.len() - 1);
            x[lo..=hi].iter().sum::<f32>() / (hi - lo + 1) as f32
        })
        .collect()
}

fn stats(a: &[f32], b: &[f64]) -> (f64, f64) {
    let n = a.len().min(b.len());
    let (a, b): (Vec<f64>, Vec<f64>) = (a[..n].iter().map(|&v| v as f64).collect(), b[..n].to_vec());
    let ma = a.iter().sum::<f64>() / n as f64;
    let mb = b.iter().sum::<f64>() / n as f64;
    let (mut sab, mut saa, mut sbb, mut mae) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        sab += (a[i] - ma) * (b[i] - mb);
        saa += (a[i] - ma).powi(2);
        sbb += (b[i] - mb).powi(2);
        mae += (a[i] - b[i]).abs();
    }
    (sab / (saa * sbb).sqrt(), mae / n as f64)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (mut x, info, _) = decode_file_mono(&args[1], WavReader::open(&args[1])?.info().sample_rate)?;
    let sr = info.sample_rate;
    let frame_s: f64 = args.get(3).and_then(|v| v.parse().ok()).unwrap_or(0.020);
    let pre: f32 = args.get(4).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    let sr = sr as f64;
    let text = std::fs::read_to_string(&args[2])?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap_or("").split(',').map(String::from).collect();
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    let refcol = |name: &str| -> Vec<f64> {
        let i = header.iter().position(|h| h == name).unwrap_or(0);
        rows.iter().map(|r| r[i]).collect()
    };
    if pre != 0.0 {
        for i in (1..x.len()).rev() {
            x[i] -= pre * x[i - 1];
        }
    }
    let flen = (frame_s * sr).round() as usize;
    let hop = (0.01 * sr).round() as usize;
    let nfft = next_pow2(flen);
    let bin_hz = sr / nfft as f64;
    let win = window_f32(WindowKind::Hamming, flen);
    let mut sp = Spectrum::new(nfft);
    let nb = sp.n_bins();
    let n_frames = rows.len();
    let mut out: BTreeMap<String, Vec<f32>> = BTreeMap::new();
    let mut push = |k: &str, v: f32| out.entry(k.to_string()).or_default().push(v);
    let mut frame = vec![0.0f32; flen];
    let mut mag = vec![0.0f32; nb];
    let mut pow = vec![0.0f32; nb];
    let mut lmag = vec![0.0f32; nb];
    let mut ldb = vec![0.0f32; nb];
    let mut loud = Loudness::egemaps(nfft, sr);
    let mut loud_s = Loudness::new(nfft, sr, 26, 20.0, 8000.0, 0.33);
    let fbm = TriangularFilterbank::new(26, nfft, sr, 20.0, 8000.0, FreqScale::Mel);
    let mut mf = Mfcc::new(26, 1, 4, 22.0, 1e-8);
    let mut mel = vec![0.0f32; 26];
    let mut cep = vec![0.0f32; 4];
    let mut flux_mn = SpectralFlux::new(nb, true);
    let mut flux_pn = SpectralFlux::new(nb, true);
    let mut flux_mu = SpectralFlux::new(nb, false);
    let mut flux_mu2 = SpectralFlux::new(nb, false);
    let mut flux_pu = SpectralFlux::new(nb, false);
    let (f5a, f5b) = band_bins(0.0, 5000.0, bin_hz, nb);
    let mut flux_m5 = SpectralFlux::new(f5b - f5a + 1, true);
    for t in 0..n_frames {
        let s = t * hop;
        for j in 0..flen {
            frame[j] = x.get(s + j).copied().unwrap_or(0.0) * win[j];
        }
        sp.magnitude(&frame, &mut mag);
        for k in 0..nb {
            pow[k] = mag[k] * mag[k];
            lmag[k] = mag[k].max(1e-10).ln();
            ldb[k] = 10.0 * pow[k].max(1e-20).log10();
        }
        push("loud_pow", loud.compute(&pow));
        push("loud_pow_32768", loud_s.compute(&pow.iter().map(|v| v * 1.0737e9).collect::<Vec<_>>()));
        push("loud_mag", loud.compute(&mag));
        fbm.apply(&pow, &mut mel);
        mf.compute(&mel, &mut cep);
        for (i, &c) in cep.iter().take(4).enumerate() {
            push(&format!("mfcc{}_pow", i + 1), c);
        }
        fbm.apply(&mag, &mut mel);
        mf.compute(&mel, &mut cep);
        for (i, &c) in cep.iter().take(4).enumerate() {
            push(&format!("mfcc{}_mag", i + 1), c);
        }
        push("alpha_pow", alpha_ratio(&pow, bin_hz, (50.0, 1000.0), (1000.0, 5000.0)));
        push("alpha_mag", alpha_ratio(&mag, bin_hz, (50.0, 1000.0), (1000.0, 5000.0)));
        push("alpha_mag20", 2.0 * alpha_ratio(&mag, bin_hz, (50.0, 1000.0), (1000.0, 5000.0)));
        push("hamm_pow", hammarberg_index(&pow, bin_hz, (0.0, 2000.0), (2000.0, 5000.0)));
        push("hamm_mag", hammarberg_index(&mag, bin_hz, (0.0, 2000.0), (2000.0, 5000.0)));
        push("hamm_mag20", 2.0 * hammarberg_index(&mag, bin_hz, (0.0, 2000.0), (2000.0, 5000.0)));
        for (nm, lo, hi) in [("s0", 0.0, 500.0), ("s5", 500.0, 1500.0)] {
            push(&format!("{nm}_db"), band_slope(&ldb, bin_hz, lo, hi));
            push(&format!("{nm}_lnmag"), band_slope(&lmag, bin_hz, lo, hi));
            push(&format!("{nm}_mag"), band_slope(&mag, bin_hz, lo, hi));
            push(&format!("{nm}_pow"), band_slope(&pow, bin_hz, lo, hi));
        }
        push("flux_magnorm", flux_mn.compute(&mag));
        {
            let f = flux_mu.compute(&mag);
            push("flux_sqrtmag", f.sqrt());
            push("flux_mag_overN", f / nb as f32);
            push("flux_mag_overN2", f / (nfft * nfft) as f32);
        }
        for (nm, lo, hi) in [("s0", 0.0, 500.0), ("s5", 500.0, 1500.0)] {
            let (a, b) = band_bins(lo, hi, bin_hz, nb);
            let fit = |xs: &dyn Fn(usize) -> f64, ys: &dyn Fn(usize) -> f64| -> f32 {
                let n = (b - a + 1) as f64;
                let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
                for k in a..=b {
                    let x = xs(k);
                    let y = ys(k);
                    sx += x;
                    sy += y;
                    sxx += x * x;
                    sxy += x * y;
                }
                ((n * sxy - sx * sy) / (n * sxx - sx * sx)) as f32
            };
            let hz = |k: usize| k as f64 * bin_hz;
            let bark = |k: usize| FreqScale::Bark.from_hz(k as f64 * bin_hz);
            let dbv = |k: usize| ldb[k] as f64;
            let dbf = |k: usize| 10.0 * ((pow[k] as f64) + 1e-6).log10();
            let lg = |k: usize| (pow[k] as f64).max(1e-30).log10();
            push(&format!("{nm}_dbbark"), fit(&bark, &dbv));
            push(&format!("{nm}_dbfloor"), fit(&hz, &dbf));
            push(&format!("{nm}_log10"), fit(&hz, &lg));
            for (an, alpha) in [("a16", 1.6f64), ("a0625", 0.625)] {
                let bh = bin_hz * alpha;
                push(&format!("{nm}_db_{an}"), band_slope(&ldb, bh, lo, hi));
            }
            let (a1, b1) = band_bins(lo.max(1.0), hi, bin_hz, nb);
            let _ = (a1, b1);
            for (fnm, fl) in
                [("f1e-4", 1e-4f64), ("f1e-3", 1e-3), ("f1e-2", 1e-2), ("f1e-1", 1e-1), ("f1", 1.0), ("f10", 10.0)]
            {
                let dbm = |k: usize| 10.0 * (pow[k] as f64).max(fl).log10();
                push(&format!("{nm}_clamp{fnm}"), fit(&hz, &dbm));
            }
            push(&format!("{nm}_db_nodc"), band_slope(&ldb, bin_hz, lo.max(bin_hz), hi));
            push(&format!("{nm}_db_excl"), band_slope(&ldb, bin_hz, lo + 0.01, hi - 0.01));
        }
        push("flux_pownorm", flux_pn.compute(&pow));
        push("flux_mag", flux_mu2.compute(&mag));
        push("flux_pow", flux_pu.compute(&pow));
        push("flux_mag5k", flux_m5.compute(&mag[f5a..=f5b]));
    }
    let targets: &[(&str, &str)] = &[
        ("Loudness_sma3", "loud"),
        ("mfcc1_sma3", "mfcc1"),
        ("mfcc2_sma3", "mfcc2"),
        ("mfcc3_sma3", "mfcc3"),
        ("mfcc4_sma3", "mfcc4"),
        ("alphaRatio_sma3", "alpha"),
        ("hammarbergIndex_sma3", "hamm"),
        ("slope0-500_sma3", "s0_"),
        ("slope500-1500_sma3", "s5_"),
        ("spectralFlux_sma3", "flux"),
    ];
    if let Ok(dump) = std::env::var("DUMP") {
        let (col, key) = dump.split_once(':').unwrap_or(("", ""));
        let r = refcol(col);
        let v = sma3(&out[key]);
        for t in (0..r.len()).step_by(7) {
            println!("{t} {:.4} {:.4}", v[t], r[t]);
        }
        return Ok(());
    }
    for (col, prefix) in targets {
        let r = refcol(col);
        for (k, v) in out.iter().filter(|(k, _)| k.starts_with(prefix)) {
            let sm = sma3(v);
            let (rr, mae) = stats(&sm, &r);
            let (rr0, _) = stats(v, &r);
            println!(
                "{col:22} {k:16} r={rr:.4} (raw {rr0:.4}) mae={mae:.4e} ours0={:.4} ref0={:.4} ours1={:.4} ref1={:.4}",
                sm[0], r[0], sm[1], r[1]
            );
        }
    }
    Ok(())
}
