//! Value parsers for flags whose domain is narrower than their type: a value outside it
//! is a usage error at parse time (exit 2, with clap's message naming the flag), before
//! any file is read.

/// A number of seconds, metres or a tolerance: finite and `> 0`.
pub fn positive(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} is not positive"))
    }
}

/// A normalised rate: finite, in `[0, 1)` (a rate of 1 is never exceeded).
pub fn rate(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if (0.0..1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is not a rate in [0, 1)"))
    }
}

/// ε of eq. (2): in `(0.5, 1)`.
pub fn confidence(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v > 0.5 && v < 1.0 {
        Ok(v)
    } else {
        Err(format!("{v} is not in (0.5, 1)"))
    }
}

/// A fraction: finite, in `(0, 1]`.
pub fn fraction(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!("{v} is not a fraction in (0, 1]"))
    }
}

/// A count of at least 1.
pub fn at_least_one(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err("must be at least 1".to_owned()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("`{s}` is not a whole number")),
    }
}

/// `--rates`: a comma-separated list of rates in `[0, 1)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rates(pub Vec<f64>);

/// Parses `--rates`.
pub fn rates(s: &str) -> Result<Rates, String> {
    relaynet::bench::parse_rates(s)
        .map(Rates)
        .map_err(|e| without_flag(&e.to_string()))
}

/// The library's message without the flag it starts with (clap names the flag).
fn without_flag(message: &str) -> String {
    message
        .split_once(": ")
        .filter(|(head, _)| head.starts_with("--"))
        .map_or(message, |(_, rest)| rest)
        .to_owned()
}

/// `--robots`: team sizes `A..B`, `A` or `A,B,C`, each at least 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Robots(pub Vec<usize>);

/// Parses `--robots`.
pub fn robots(s: &str) -> Result<Robots, String> {
    let sizes = relaynet::bench::parse_robots(s).map_err(|e| without_flag(&e.to_string()))?;
    if sizes.contains(&0) {
        return Err("a team has at least 1 robot".to_owned());
    }
    Ok(Robots(sizes))
}

/// `--seeds`: run seeds `A..B` (inclusive) or `A,B,C`.
#[derive(Clone, Debug, PartialEq)]
pub struct Seeds(pub Vec<u64>);

/// Parses `--seeds`.
pub fn seeds(s: &str) -> Result<Seeds, String> {
    let bad = || format!("`{s}`: give seeds as A..B or A,B,C");
    let out: Vec<u64> = match s.split_once("..") {
        Some((a, b)) => {
            let (a, b): (u64, u64) = (
                a.trim().parse().map_err(|_| bad())?,
                b.trim().parse().map_err(|_| bad())?,
            );
            (a..=b).collect()
        }
        None => s
            .split(',')
            .map(|x| x.trim().parse().map_err(|_| bad()))
            .collect::<Result<_, _>>()?,
    };
    if out.is_empty() {
        return Err(bad());
    }
    Ok(Seeds(out))
}

fn finite(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("`{s}` is not a finite number")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domains_hold_at_their_edges() {
        assert!(rate("0").is_ok() && rate("0.99").is_ok());
        assert!(rate("1").is_err() && rate("-0.1").is_err() && rate("nan").is_err());
        assert!(confidence("0.8").is_ok());
        assert!(confidence("0.5").is_err() && confidence("1").is_err());
        assert!(positive("1e-3").is_ok());
        assert!(positive("0").is_err() && positive("inf").is_err());
        assert_eq!(at_least_one("3"), Ok(3));
        assert!(at_least_one("0").is_err() && at_least_one("-1").is_err());
        assert_eq!(rates("0.11, 0.5").unwrap(), Rates(vec![0.11, 0.5]));
        assert!(rates("0.11,1.5").is_err());
        assert_eq!(robots("3..5").unwrap(), Robots(vec![3, 4, 5]));
        assert_eq!(seeds("1..3").unwrap(), Seeds(vec![1, 2, 3]));
        assert_eq!(seeds("4, 9").unwrap(), Seeds(vec![4, 9]));
        assert!(seeds("3..1").is_err() && seeds("x").is_err());
        assert!(robots("0..2").is_err());
        assert_eq!(rates("1.5").unwrap_err(), "`1.5` is not a rate in [0, 1)");
        assert_eq!(robots("x").unwrap_err(), "expected A..B, A or A,B,C");
    }
}
