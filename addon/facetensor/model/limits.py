"""The paper's range for every statistical control: within ±3 standard deviations."""

LIMIT_SD = 3.0
