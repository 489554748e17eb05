// The host side of the Arduino stand-in: the simulator link, the motor endpoint, the clock,
// Serial and main(). Plain POSIX; no part of the Pixy2 library.
#include <errno.h>
#include <fcntl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include "Arduino.h"
#include "SimLink.h"
#include "SimMotors.h"
#include "SPI.h"

HostSerial Serial;

static void link_closed()
{
  fprintf(stderr, "the simulator closed the link (the run has ended)\n");
  fflush(stdout);
  exit(0);
}

static int connect_unix(const char *path)
{
  int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  if (fd < 0)
    return -1;
  struct sockaddr_un a;
  memset(&a, 0, sizeof a);
  a.sun_family = AF_UNIX;
  strncpy(a.sun_path, path, sizeof a.sun_path - 1);
  if (connect(fd, (struct sockaddr *)&a, sizeof a) < 0)
  {
    ::close(fd);
    return -1;
  }
  return fd;
}

static bool read_all(int fd, uint8_t *buf, size_t len)
{
  while (len)
  {
    ssize_t n = read(fd, buf, len);
    if (n < 0 && errno == EINTR)
      continue;
    if (n <= 0)
      return false;
    buf += n;
    len -= n;
  }
  return true;
}

static bool write_all(int fd, const uint8_t *buf, size_t len)
{
  while (len)
  {
    ssize_t n = write(fd, buf, len);
    if (n < 0 && errno == EINTR)
      continue;
    if (n <= 0)
      return false;
    buf += n;
    len -= n;
  }
  return true;
}

// ---- Link2Sim ---------------------------------------------------------------------------

int8_t Link2Sim::open(uint32_t arg)
{
  unsigned camera = 1;
  if (arg >= 1 && arg <= 3)
    camera = arg;
  else if (getenv("PIXY2_CAMERA"))
    camera = atoi(getenv("PIXY2_CAMERA"));
  char var[32];
  snprintf(var, sizeof var, "PIXYTRACK_PIXY2_%u", camera);
  const char *path = getenv(var);
  if (!path)
  {
    fprintf(stderr, "Link2Sim: %s is not set (run under pixytrack)\n", var);
    return -1;
  }
  struct stat st;
  if (stat(path, &st) == 0 && S_ISCHR(st.st_mode))
    m_fd = ::open(path, O_RDWR | O_NOCTTY);
  else
    m_fd = connect_unix(path);
  if (m_fd < 0)
  {
    fprintf(stderr, "Link2Sim: cannot open %s: %s\n", path, strerror(errno));
    return -1;
  }
  return 0;
}

void Link2Sim::close()
{
  if (m_fd >= 0)
    ::close(m_fd);
  m_fd = -1;
}

int16_t Link2Sim::recv(uint8_t *buf, uint8_t len, uint16_t *cs)
{
  if (!read_all(m_fd, buf, len))
    link_closed();
  if (cs)
  {
    *cs = 0;
    for (uint8_t i = 0; i < len; i++)
      *cs += buf[i];
  }
  return len;
}

int16_t Link2Sim::send(uint8_t *buf, uint8_t len)
{
  if (!write_all(m_fd, buf, len))
    link_closed();
  return len;
}

// ---- the motor endpoint and the clock -----------------------------------------------------

static int motor_fd = -1;

// Sends one JSON line, returns the simulated time of the answer, s.
static double motor_call(const char *line)
{
  if (motor_fd < 0)
  {
    const char *path = getenv("PIXYTRACK_MOTORS");
    if (!path || (motor_fd = connect_unix(path)) < 0)
    {
      fprintf(stderr, "SimMotors: cannot reach PIXYTRACK_MOTORS (run under pixytrack)\n");
      exit(2);
    }
  }
  if (!write_all(motor_fd, (const uint8_t *)line, strlen(line)))
    link_closed();
  char reply[128];
  size_t n = 0;
  for (;;)
  {
    uint8_t c;
    if (!read_all(motor_fd, &c, 1))
      link_closed();
    if (c == '\n')
      break;
    if (n + 1 < sizeof reply)
      reply[n++] = (char)c;
  }
  reply[n] = 0;
  const char *t = strstr(reply, "\"t\":");
  return t ? atof(t + 4) : 0.0;
}

void SimMotors::setSpeeds(double left, double right)
{
  char line[128];
  snprintf(line, sizeof line, "{\"w_left\": %.17g, \"w_right\": %.17g}\n", left, right);
  motor_call(line);
}

static double env_num(const char *k, double d)
{
  const char *v = getenv(k);
  return v ? atof(v) : d;
}

double SimMotors::rate() { return env_num("PIXYTRACK_RATE", 60.0); }
double SimMotors::wheelRadius() { return env_num("PIXYTRACK_WHEEL_RADIUS", 0.047); }
double SimMotors::halfTrack() { return env_num("PIXYTRACK_HALF_TRACK", 0.365); }

unsigned long millis() { return (unsigned long)(motor_call("{\"time\": null}\n") * 1000.0 + 0.5); }
unsigned long micros() { return (unsigned long)(motor_call("{\"time\": null}\n") * 1e6 + 0.5); }

void delay(unsigned long ms)
{
  char line[64];
  snprintf(line, sizeof line, "{\"sleep\": %.6f}\n", ms / 1000.0);
  motor_call(line);
}

void delayMicroseconds(unsigned int) {}

// ---- SPI: the library's default link -------------------------------------------------------

SPIClass SPI;
static Link2Sim spi_link;
static bool spi_open = false;
static uint8_t spi_req[512];
static unsigned spi_req_n = 0;
static bool spi_reading = false;
static uint8_t spi_head[6];
static unsigned spi_head_n = 0;
static unsigned spi_left = 0;

void SPIClass::begin()
{
  if (!spi_open)
  {
    if (spi_link.open(0) < 0)
      exit(2);
    spi_open = true;
  }
}

uint8_t SPIClass::transfer(uint8_t out)
{
  if (!spi_open)
    begin();
  if (!spi_reading)
  {
    // Gather a request: sync (2 bytes), type, length, [checksum (2)], payload.
    spi_req[spi_req_n++] = out;
    if (spi_req_n == 2 && !(spi_req[1] == 0xc1 && (spi_req[0] == 0xae || spi_req[0] == 0xaf)))
    {
      spi_req[0] = spi_req[1];
      spi_req_n = 1;
    }
    unsigned head = (spi_req_n >= 1 && spi_req[0] == 0xaf) ? 6 : 4;
    if (spi_req_n >= 4 && spi_req_n == head + spi_req[3])
    {
      spi_link.send(spi_req, (uint8_t)spi_req_n);
      spi_req_n = 0;
      spi_reading = true;
      spi_head_n = 0;
    }
    return 0;
  }
  // Clock in the reply: its 6-byte header, then its payload.
  uint8_t c;
  spi_link.recv(&c, 1);
  if (spi_head_n < 6)
  {
    spi_head[spi_head_n++] = c;
    if (spi_head_n == 6)
    {
      spi_left = spi_head[3];
      if (spi_left == 0)
        spi_reading = false;
    }
  }
  else if (--spi_left == 0)
    spi_reading = false;
  return c;
}

int main()
{
  setup();
  for (;;)
    loop();
}
