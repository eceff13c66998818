string stage
uint64 samples
float32 p50_ms
float32 p99_ms
float32 max_ms
