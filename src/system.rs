//! What this machine can give: the limits that both the scene loaders and the scheduler check
//! requests against before they allocate (so neither depends on the other for them).

/// Memory this machine can give, from /proc/meminfo (Linux), else a conservative 8 GiB.
pub fn available_memory() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            m.lines()
                .find(|l| l.starts_with("MemAvailable:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map_or(8 << 30, |kb| kb * 1024)
}

#[cfg(test)]
mod tests {
    #[test]
    fn available_memory_is_positive_and_below_the_address_space() {
        let m = super::available_memory();
        assert!(m > 0 && m < (1u64 << 50), "{m}");
    }
}
