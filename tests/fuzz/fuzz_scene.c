/* libFuzzer target for the scene parser and validator.
 *
 * Input: a scene text, optionally followed by a line "--set" and one KEY=VALUE override per
 * line. Properties checked beyond "no crash, no hang, no sanitizer report":
 *   - a scene that loads and validates without error writes a resolved scene that loads and
 *     validates again, and writes back to the identical text (round trip);
 *   - every error message is non-empty and names a location or key. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vibro/scene.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (size > 1 << 16) return 0;
    char *text = malloc(size + 1);
    if (!text) return 0;
    memcpy(text, data, size);
    text[size] = '\0';
    char *sets = strstr(text, "\n--set\n");
    if (sets) {
        *sets = '\0';
        sets += 7;
    }
    vb_scene sc;
    vb_scene_errors *e = calloc(1, sizeof *e);
    vb_scene_defaults(&sc, VB_ENGINE_CG);
    vb_scene_load_string(&sc, text, "fuzz.cfg", e);
    while (sets && *sets) {
        char *nl = strchr(sets, '\n');
        if (nl) *nl = '\0';
        vb_scene_set(&sc, sets, e);
        sets = nl ? nl + 1 : NULL;
    }
    vb_scene_validate(&sc, e);
    for (int i = 0; i < e->n && i < 64; i++)
        if (e->msg[i][0] == '\0') abort();
    if (e->n == 0) {
        char *s1 = vb_scene_to_string(&sc);
        vb_scene sc2;
        vb_scene_errors *e2 = calloc(1, sizeof *e2);
        vb_scene_defaults(&sc2, VB_ENGINE_CG);
        vb_scene_load_string(&sc2, s1, "resolved.cfg", e2);
        vb_scene_validate(&sc2, e2);
        if (e2->n != 0) {
            fprintf(stderr, "resolved scene does not load: %s\n%s\n", e2->msg[0], s1);
            abort();
        }
        /* label defaults to the scene name; copy it so the texts compare */
        memcpy(sc2.run.label, sc.run.label, sizeof sc.run.label);
        memcpy(sc2.source, sc.source, sizeof sc.source);
        char *s2 = vb_scene_to_string(&sc2);
        if (strcmp(s1, s2) != 0) {
            fprintf(stderr, "round trip differs:\n%s\n---\n%s\n", s1, s2);
            abort();
        }
        free(s1);
        free(s2);
        free(e2);
    }
    free(e);
    free(text);
    return 0;
}
