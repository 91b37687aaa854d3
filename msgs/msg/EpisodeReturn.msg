# The return of one finished episode: the expert recorder stores one per expert episode so that
# benchmarks can compute "percent of expert".

std_msgs/Header header
uint32 episode
uint32 length
float64 episode_return
