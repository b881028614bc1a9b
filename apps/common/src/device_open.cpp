#include "hc/app/device_open.hpp"

#include <string>
#include <utility>

#include "hc/rt/clock.hpp"

namespace hc::app {

Expected<std::unique_ptr<OpenedDevice>> OpenedDevice::open(const hal::DeviceConfig& device,
                                                           const DeviceOpenOptions& options) {
  std::unique_ptr<OpenedDevice> d(new OpenedDevice());
  d->options_ = options;
  if (!d->options_.now) d->options_.now = [] { return monotonicNs(); };
  if (!device.simulation.empty()) {
    hal::SimulatedExoOptions so;
    so.now = d->options_.now;
    so.advance = d->options_.advance;
    so.boot = false;
    so.can = options.can;
    so.drive_setup = options.drive_setup;
    auto sx = hal::SimulatedExo::create(device, so);
    if (!sx) return fail(sx.error());
    d->sim_ = std::move(*sx);
    return d;
  }
  std::vector<hal::BusTransport> buses;
  for (const hal::DeviceBusConfig& bc : device.buses) {
    hal::SocketCanConfig sc;
    sc.interface = bc.interface;
    sc.rcvbuf_bytes = options.rcvbuf_bytes;
    auto sock = hal::SocketCanTransport::open(sc);
    if (!sock) return fail(sock.error().withContext("bus '" + bc.name + "'"));
    d->sockets_.push_back(std::move(*sock));
    buses.push_back({bc.name, d->sockets_.back().get()});
  }
  auto exo = hal::CanExo::create(device, buses, options.can);
  if (!exo) return fail(exo.error());
  d->can_ = std::make_unique<hal::CanExo>(std::move(*exo));
  return d;
}

Expected<void> OpenedDevice::boot() {
  if (sim_) return sim_->boot();
  return can_->boot({}, options_.now);
}

hal::HapticDevice& OpenedDevice::device() noexcept {
  if (sim_) return *sim_;
  return *can_;
}

hal::CanExo& OpenedDevice::exo() noexcept { return sim_ ? sim_->exo() : *can_; }

const hal::CanExo& OpenedDevice::exo() const noexcept { return sim_ ? sim_->exo() : *can_; }

}  // namespace hc::app
