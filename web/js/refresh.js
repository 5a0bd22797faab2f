// Run an async refresh every intervalMs and on demand, never two at once: a request made
// while one runs is folded into one more run right after it.

export function refresher(refresh, intervalMs) {
  let running = null;
  let again = false;
  const trigger = () => {
    if (running) {
      again = true;
      return running;
    }
    running = (async () => {
      do {
        again = false;
        try {
          await refresh();
        } catch (error) {
          console.warn("refresh failed:", error.message); // the next tick tries again
        }
      } while (again);
      running = null;
    })();
    return running;
  };
  const timer = setInterval(trigger, intervalMs);
  return { trigger, stop: () => clearInterval(timer) };
}
