#!/usr/bin/env python3
"""Re-encodes PNG files losslessly and smaller (standard library only): an RGBA image whose
alpha is opaque becomes RGB, one of at most 256 colours becomes a palette image, others get
a per-row filter choice and zlib level 9. The pixels are checked to be unchanged; a file is
replaced only if the new one is smaller. Usage: shrink-png.py FILE.png ..."""
import zlib, struct, sys
def chunks(d):
    i=8
    while i < len(d):
        n,=struct.unpack('>I',d[i:i+4]); t=d[i+4:i+8]; yield t, d[i+8:i+8+n]; i+=12+n
def paeth(a,b,c):
    p=a+b-c; pa=abs(p-a); pb=abs(p-b); pc=abs(p-c)
    return a if pa<=pb and pa<=pc else (b if pb<=pc else c)
def decode(path):
    d=open(path,'rb').read(); idat=b''; pal=trns=None
    for t,c in chunks(d):
        if t==b'IHDR': w,h,bd,ct,_,_,il=struct.unpack('>IIBBBBB',c)
        elif t==b'IDAT': idat+=c
        elif t==b'PLTE': pal=c
        elif t==b'tRNS': trns=c
    assert bd==8 and il==0 and ct in (2,3,6), (bd,ct,il)
    bpp={2:3,3:1,6:4}[ct]; raw=zlib.decompress(idat); stride=w*bpp
    rows=[]; prev=bytearray(stride); i=0
    for y in range(h):
        f=raw[i]; line=bytearray(raw[i+1:i+1+stride]); i+=1+stride
        for x in range(stride):
            a=line[x-bpp] if x>=bpp else 0; b=prev[x]; c=prev[x-bpp] if x>=bpp else 0
            if f==1: line[x]=(line[x]+a)&255
            elif f==2: line[x]=(line[x]+b)&255
            elif f==3: line[x]=(line[x]+((a+b)>>1))&255
            elif f==4: line[x]=(line[x]+paeth(a,b,c))&255
        rows.append(bytes(line)); prev=line
    if ct==3:
        n=4 if trns else 3
        ents=[pal[3*i:3*i+3]+(bytes([trns[i]]) if trns else b'') for i in range(len(pal)//3)]
        rows=[b''.join(ents[v] for v in r) for r in rows]; ct=6 if trns else 2; bpp=n
    return w,h,ct,bpp,rows
def encode(path,w,h,ct,bpp,rows):
    # RGBA with opaque alpha -> RGB
    if ct==6 and all(r[3::4]==b'\xff'*w for r in rows):
        rows=[bytes(b for j,b in enumerate(r) if j%4!=3) for r in rows]; ct=2; bpp=3
    colors=set()
    for r in rows:
        for x in range(0,len(r),bpp):
            colors.add(r[x:x+bpp])
            if len(colors)>256: break
        if len(colors)>256: break
    out=bytearray()
    if len(colors)<=256:
        pal=sorted(colors); idx={c:i for i,c in enumerate(pal)}
        for r in rows:
            out.append(0); out.extend(idx[r[x:x+bpp]] for x in range(0,len(r),bpp))
        ihdr=struct.pack('>IIBBBBB',w,h,8,3,0,0,0); extra=[(b'PLTE',b''.join(pal) if bpp==3 else b''.join(c[:3] for c in pal))]
        if bpp==4: extra.append((b'tRNS',bytes(c[3] for c in pal)))
    else:
        prev=bytes(len(rows[0]))
        for r in rows:
            best=None
            for f in range(5):
                line=bytearray(len(r))
                for x in range(len(r)):
                    a=r[x-bpp] if x>=bpp else 0; b=prev[x]; c=prev[x-bpp] if x>=bpp else 0
                    p=(0,a,b,(a+b)>>1,paeth(a,b,c))[f]
                    line[x]=(r[x]-p)&255
                s=sum(v if v<128 else 256-v for v in line)
                if best is None or s<best[0]: best=(s,f,line)
            out.append(best[1]); out.extend(best[2]); prev=r
        ihdr=struct.pack('>IIBBBBB',w,h,8,ct,0,0,0); extra=[]
    def chunk(t,c): return struct.pack('>I',len(c))+t+c+struct.pack('>I',zlib.crc32(t+c)&0xffffffff)
    data=b'\x89PNG\r\n\x1a\n'+chunk(b'IHDR',ihdr)+b''.join(chunk(t,c) for t,c in extra)+chunk(b'IDAT',zlib.compress(bytes(out),9))+chunk(b'IEND',b'')
    open(path,'wb').write(data)
def rgb(t):
    w,h,ct,bpp,rows=t
    if ct==6 and all(r[3::4]==b'\xff'*w for r in rows):
        rows=[bytes(b for j,b in enumerate(r) if j%4!=3) for r in rows]
    return w,h,rows
for p in sys.argv[1:]:
    import os; before=os.path.getsize(p); t=decode(p); encode(p+'.tmp',*t)
    assert rgb(decode(p+'.tmp'))==rgb(t), p+': the re-encoded pixels differ'
    after=os.path.getsize(p+'.tmp')
    if after<before: os.replace(p+'.tmp',p)
    else: os.remove(p+'.tmp')
    print(p,before,'->',min(before,after))
