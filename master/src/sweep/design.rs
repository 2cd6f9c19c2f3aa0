//! Which runs a sweep makes: a grid (the cartesian product of value lists) and/or a seeded
//! random sample (uniform over ranges), as the command line and a sweep file spell them.

use std::path::Path;

use crate::human::Human;

/// One grid axis: a parameter and the values it takes.
#[derive(Clone, Debug, PartialEq)]
pub struct GridAxis {
    pub name: String,
    pub values: Vec<f64>,
}

/// One random parameter, uniform over `[low, high)`.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomRange {
    pub name: String,
    pub low: f64,
    pub high: f64,
}

/// Which runs: the grid, the random ranges, how many random samples and the seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    pub grid: Vec<GridAxis>,
    pub random: Vec<RandomRange>,
    pub samples: usize,
    pub seed: u64,
}

impl Default for Design {
    fn default() -> Design {
        Design {
            grid: Vec::new(),
            random: Vec::new(),
            samples: 16,
            seed: 1,
        }
    }
}

fn split_assignment<'a>(flag: &str, text: &'a str) -> Result<(&'a str, &'a str), String> {
    let (name, values) = text
        .split_once('=')
        .ok_or_else(|| format!("{flag} `{text}`: expected NAME=..."))?;
    // The name is looked up in the system once it is loaded: bare for a single FMU,
    // instance.variable in a system.
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("{flag} `{text}`: the name is empty"));
    }
    Ok((name, values.trim()))
}

fn number(flag: &str, text: &str, field: &str) -> Result<f64, String> {
    field
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("{flag} `{text}`: `{field}` is not a finite number"))
}

/// `NAME=START:STOP:COUNT` (COUNT evenly spaced values, both ends included) or
/// `NAME=V1,V2,...`.
pub fn parse_grid(text: &str) -> Result<GridAxis, String> {
    let (name, spec) = split_assignment("--grid", text)?;
    let values = if spec.contains(':') {
        let parts: Vec<&str> = spec.split(':').collect();
        let [start, stop, count] = parts[..] else {
            return Err(format!("--grid `{text}`: expected START:STOP:COUNT"));
        };
        let (start, stop) = (
            number("--grid", text, start)?,
            number("--grid", text, stop)?,
        );
        let count: usize = count
            .trim()
            .parse()
            .ok()
            .filter(|&n| n >= 1)
            .ok_or_else(|| {
                format!("--grid `{text}`: COUNT `{count}` is not a whole number >= 1")
            })?;
        if count == 1 {
            vec![start]
        } else {
            // From the index, not by summing, so the last value is STOP exactly.
            (0..count)
                .map(|i| {
                    if i + 1 == count {
                        stop
                    } else {
                        start + (stop - start) * i as f64 / (count - 1) as f64
                    }
                })
                .collect()
        }
    } else {
        spec.split(',')
            .map(|v| number("--grid", text, v))
            .collect::<Result<Vec<_>, _>>()?
    };
    Ok(GridAxis {
        name: name.to_string(),
        values,
    })
}

/// `NAME=LOW..HIGH`.
pub fn parse_random(text: &str) -> Result<RandomRange, String> {
    let (name, spec) = split_assignment("--random", text)?;
    let (low, high) = spec
        .split_once("..")
        .ok_or_else(|| format!("--random `{text}`: expected LOW..HIGH"))?;
    let (low, high) = (
        number("--random", text, low)?,
        number("--random", text, high)?,
    );
    if low > high {
        return Err(format!(
            "--random `{text}`: LOW {} is above HIGH {}",
            Human(low),
            Human(high)
        ));
    }
    Ok(RandomRange {
        name: name.to_string(),
        low,
        high,
    })
}

impl Design {
    /// Adds the lines of a sweep file: `grid NAME=...`, `random NAME=...`, `samples N`,
    /// `seed S`; `#` starts a comment.
    pub fn read_file(&mut self, path: &Path) -> Result<(), String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let at = |e: String| format!("{}: line {}: {e}", path.display(), i + 1);
            let (key, rest) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
            let rest = rest.trim();
            match key {
                "grid" => self.grid.push(parse_grid(rest).map_err(at)?),
                "random" => self.random.push(parse_random(rest).map_err(at)?),
                "samples" => {
                    self.samples = rest
                        .parse()
                        .map_err(|_| at(format!("samples `{rest}` is not a whole number")))?
                }
                "seed" => {
                    self.seed = rest
                        .parse()
                        .map_err(|_| at(format!("seed `{rest}` is not a whole number")))?
                }
                other => {
                    return Err(at(format!(
                        "unknown key `{other}` (expected grid, random, samples or seed)"
                    )))
                }
            }
        }
        Ok(())
    }

    /// The swept parameters: grid axes first, then random ones.
    pub fn names(&self) -> Vec<String> {
        self.grid
            .iter()
            .map(|a| a.name.clone())
            .chain(self.random.iter().map(|r| r.name.clone()))
            .collect()
    }

    /// Every run's values, in the order of [`Design::names`]. The last grid axis varies
    /// fastest; the random draws are the same for every grid point.
    pub fn runs(&self) -> Vec<Vec<f64>> {
        let mut points: Vec<Vec<f64>> = vec![Vec::new()];
        for axis in &self.grid {
            points = points
                .iter()
                .flat_map(|p| {
                    axis.values.iter().map(move |&v| {
                        let mut q = p.clone();
                        q.push(v);
                        q
                    })
                })
                .collect();
        }
        if self.random.is_empty() {
            return points;
        }
        let mut rng = SplitMix64(self.seed);
        let draws: Vec<Vec<f64>> = (0..self.samples)
            .map(|_| {
                self.random
                    .iter()
                    .map(|r| r.low + (r.high - r.low) * rng.unit())
                    .collect()
            })
            .collect();
        points
            .iter()
            .flat_map(|p| {
                draws.iter().map(move |d| {
                    let mut q = p.clone();
                    q.extend_from_slice(d);
                    q
                })
            })
            .collect()
    }
}

/// SplitMix64 (Steele, Lea and Flood 2014): small, seedable, and the same sample on every
/// platform, which is all a reproducible sweep needs of a generator. Public so that tests
/// draw their samples from the same stream.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), from the top 53 bits.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}
