// Used only when the Pixy2 library given to build.sh lacks this header: the video program's
// interface is not simulated, so `pixy.video` is an empty member.
#ifndef PIXYTRACK_FALLBACK_PIXY2VIDEO_H
#define PIXYTRACK_FALLBACK_PIXY2VIDEO_H
template <class LinkType> class TPixy2;
template <class LinkType> class Pixy2Video
{
public:
  Pixy2Video(TPixy2<LinkType> *) {}
};
#endif
