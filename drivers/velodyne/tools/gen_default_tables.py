#!/usr/bin/env python3
"""Prints the tables of drivers/velodyne/src/default_tables.cpp from the ros-drivers YAML files.

Usage: gen_default_tables.py <dir with the ros-drivers/velodyne params/*.yaml>
"""
import sys

import yaml

MODELS = [('kVlp16', 'VLP16db.yaml'), ('kVlp16HiRes', 'VLP16_hires_db.yaml'),
          ('kVlp32c', 'VeloView-VLP-32C.yaml'), ('kHdl32e', '32db.yaml'), ('kVls128', 'VLS128.yaml')]


def main(base):
    print('// clang-format off: one laser per line, as generated')
    for name, fname in MODELS:
        with open(f'{base}/{fname}') as f:
            lasers = sorted(yaml.safe_load(f)['lasers'], key=lambda l: l['laser_id'])
        print(f'// {fname}: {len(lasers)} lasers (laser_id order).')
        print(f'constexpr DefaultLaser k{name[1:]}Table[] = {{')
        keys = ('rot_correction', 'vert_correction', 'dist_correction', 'vert_offset_correction',
                'horiz_offset_correction')
        for l in lasers:
            print('    {' + ', '.join(repr(float(l.get(k, 0.0))) for k in keys) + '},')
        print('};')
    print('// clang-format on')


if __name__ == '__main__':
    main(sys.argv[1])
