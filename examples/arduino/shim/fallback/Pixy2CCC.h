// Used only when the Pixy2 library given to build.sh lacks this header: the colour program's
// interface is not simulated, so `pixy.ccc` is an empty member.
#ifndef PIXYTRACK_FALLBACK_PIXY2CCC_H
#define PIXYTRACK_FALLBACK_PIXY2CCC_H
template <class LinkType> class TPixy2;
template <class LinkType> class Pixy2CCC
{
public:
  Pixy2CCC(TPixy2<LinkType> *) {}
};
#endif
