/* Structure-aware fuzzing of vibro's HDF5 readers: the fuzz input is a recipe of HDF5 objects
 * (groups, datasets and attributes of any type class, rank, shape, storage and content), built
 * into an in-memory HDF5 file (core driver, nothing on disk) that the reader under test opens.
 * Mutations then change shapes, types, sizes and values of well-formed HDF5, which is where
 * vibro's checks are, instead of HDF5's own on-disk structures.
 *
 * Recipe (little-endian): byte 0 = flags for the target, then records until the end:
 *   u8 op      0 dataset, 1 attribute, 2 group, 3 soft link (path -> data as target)
 *   u8 type    0 f64, 1 f32, 2 i64, 3 i32, 4 u8, 5 i8, 6 u64, 7 variable-length string,
 *              8 fixed-length string (size = data length), 9 u16 (others: taken modulo 10)
 *   u8 rank    0..3 (modulo 4; 0 = scalar)
 *   u8 store   bit 0 chunked (+ bit 1 deflate, up to RECIPE_MAX_DEFLATED elements), bit 2 leave
 *              the data unwritten (the fill value)
 *   u16 n, path (n bytes, made absolute)    [attribute: u16 n, name]
 *   rank x u32 dims
 *   u32 n, data (n bytes): numbers are copied into the elements (zero padded); strings: every
 *   element holds the data as its string.
 * tests/fuzz/h5_to_recipe.py turns a vibro file into a recipe (the seed corpora). */
#ifndef VIBRO_FUZZ_H5RECIPE_H
#define VIBRO_FUZZ_H5RECIPE_H

#include <stddef.h>
#include <stdint.h>
#include <hdf5.h>

/* Largest number of elements of one dataset whose data the recipe writes, and of a declared
 * (unwritten) one: bounds the harness's memory. */
#define RECIPE_MAX_WRITTEN (1u << 20)
/* Largest number of bytes the recipe writes into one dataset or attribute (what a write costs:
 * the element buffer plus its copy in the file image). The element count alone did not bound it:
 * a fixed-length string's element is as long as the record's data, and 786 432 elements of
 * 1710 bytes took 2.7 GB (findings/traj-oom-b8c8e930). */
#define RECIPE_MAX_BYTES ((size_t)8 << 20)
/* Largest dataset (elements) stored deflated. */
#define RECIPE_MAX_DEFLATED (1u << 16)

/* Build the file of the recipe (data[1..n)); returns an open file id (read-write, in memory), or
 * -1 when HDF5 refuses even an empty file. *flags gets byte 0 (0 when n == 0). */
hid_t recipe_build(const uint8_t *data, size_t n, unsigned *flags);

#endif
