-- wrk script for bench/http.py: ground-pattern asks, every Nth request a tell
-- of a fresh fact; prints one JSON line with the figures when done.
local threads = {}

function setup(thread)
  thread:set("id", #threads)
  table.insert(threads, thread)
end

function init(args)
  token = args[1]
  facts = tonumber(args[2])
  tell_every = tonumber(args[3])
  run_name = args[4] or ""
  counter, tells, acked = 0, 0, 0
  headers = { ["Authorization"] = "Bearer " .. token, ["Content-Type"] = "application/json" }
end

function request()
  counter = counter + 1
  if tell_every > 0 and counter % tell_every == 0 then
    tells = tells + 1
    local body = string.format('{"query": "triple(load%s_%d_%d, loadp, o)"}', run_name, id, tells)
    return wrk.format("POST", "/tell", headers, body)
  end
  local i = math.random(0, facts - 1)
  return wrk.format("POST", "/ask", headers, string.format('{"query": "triple(s%d, p, o%d)"}', i, i))
end

function response(status, headers, body)
  if status == 200 and string.find(body, '"ok":true', 1, true) then
    acked = acked + 1
  end
end

function done(summary, latency, requests)
  local a, t = 0, 0
  for _, thread in ipairs(threads) do
    a = a + thread:get("acked")
    t = t + thread:get("tells")
  end
  local e = summary.errors
  io.write(string.format(
    'WRK {"requests": %d, "seconds": %.3f, "errors": %d, "p50_ms": %.3f, "p99_ms": %.3f, "tells_sent": %d, "tells_acknowledged": %d}\n',
    summary.requests, summary.duration / 1e6, e.connect + e.read + e.write + e.status + e.timeout,
    latency:percentile(50) / 1000, latency:percentile(99) / 1000, t, a))
end
